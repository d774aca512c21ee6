"""A bare-torch PPO loop on the same batched env and networks: the practical ceiling on this CPU.

No TensorDict modules, no collector, no replay buffer, no ClipPPOLoss: plain ``nn.Sequential`` MLPs
(the sizes, activation and orthogonal init of :mod:`uav_rl.models`), a tanh-squashed Gaussian with a
state-independent learned std, GAE over ``[T, N]`` tensors and minibatch Adam steps. The env is stepped
through ``UAVEnv.step_and_maybe_reset`` (the one TorchRL call left; any loop on this env pays it).
``bench.perf.throughput`` times it beside our trainer and SB3; it is a yardstick, not a second trainer. With
``compile=True`` its minibatch loss (forward, and backward through AOTAutograd) runs under torch.compile, compiled
before the first batch and timed apart, and Adam is fused: with ``env.compile=true`` that is the compiled ceiling of
a PyTorch loop.

A library module, not a bench: it has no command line; ``bench.perf.throughput`` and ``bench.perf.update_levers``
import :class:`BarePPO`.
"""

from __future__ import annotations

import math
import time

import torch
from torch import nn

from uav_rl.build import make_env
from uav_rl.config import TrainConfig


def mlp(in_features: int, out_features: int, hidden: list[int], activation: type[nn.Module], gain: float) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_features, width), activation()]
        in_features = width
    layers.append(nn.Linear(in_features, out_features))
    for layer in layers:
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight, gain=2**0.5)
            nn.init.zeros_(layer.bias)
    nn.init.orthogonal_(layers[-1].weight, gain=gain)  # type: ignore[arg-type]
    return nn.Sequential(*layers)


class BarePPO:
    """PPO with ``cfg.algo``'s hyper-parameters on ``cfg.env``; :meth:`train` returns seconds per phase."""

    def __init__(self, cfg: TrainConfig, compile: bool = False) -> None:
        torch.manual_seed(cfg.seed)
        algo = self.algo = cfg.algo
        self.device = device = torch.device(cfg.device)
        self.env = make_env(cfg, num_envs=cfg.env.num_envs, seed=cfg.seed, device=device)
        if cfg.env.compile:  # as the trainer's env (uav_rl.build.make_training_env), compiled on first steps
            self.env.compile(warmup=2)
        obs, activation = self.env.observation_size, {"tanh": nn.Tanh, "relu": nn.ReLU}[algo.activation]
        self.actor = mlp(obs, 1, list(algo.hidden_sizes), activation, 0.01).to(device)
        self.critic = mlp(obs, 1, list(algo.hidden_sizes), activation, 1.0).to(device)
        self.log_std = nn.Parameter(torch.full((1,), math.log(algo.action_std_init), device=device))
        self.omega = self.env.config.omega_max
        self.optimizer = torch.optim.Adam(
            [{"params": [*self.actor.parameters(), self.log_std], "lr": algo.lr_actor},
             {"params": list(self.critic.parameters()), "lr": algo.lr_critic}], eps=algo.adam_eps,
            fused=compile or None)  # the compiled ceiling takes every lever: Adam as one kernel, as our trainer's
        self.steps = algo.frames_per_batch // cfg.env.num_envs
        self.td = self.env.reset()
        self.loss = torch.compile(self.minibatch_loss) if compile else self.minibatch_loss
        self.compile_seconds = self.compile_loss() if compile else 0.0

    def clock(self) -> float:
        """perf_counter once the device's queued work is done (a phase's time is its kernels', not their launch)."""
        if self.device.type == "cuda":
            torch.cuda.synchronize(self.device)
        return time.perf_counter()

    def compile_loss(self) -> float:
        """Compile the loss's forward and backward on a minibatch of zeros; the gradients are dropped."""
        start = self.clock()
        size, obs = self.algo.minibatch_size, self.env.observation_size
        # Distinct tensors: dynamo guards on which inputs alias, and the update's never do.
        zeros = [torch.zeros(shape, device=self.device) for shape in ((size, obs), (size, 1), size, size, size)]
        self.loss(*zeros).backward()
        self.optimizer.zero_grad(set_to_none=True)
        return self.clock() - start

    def log_prob(self, obs: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        """log pi(a | s) of the squashed action a = omega tanh(raw), tanh's Jacobian included."""
        normal = torch.distributions.Normal(self.actor(obs), self.log_std.exp())
        return (normal.log_prob(raw) - torch.log(self.omega * (1 - torch.tanh(raw) ** 2) + 1e-6)).sum(-1)

    @torch.no_grad()
    def collect(self) -> dict[str, torch.Tensor]:
        rows: dict[str, list[torch.Tensor]] = {k: [] for k in ("obs", "raw", "logp", "reward", "done", "next_value")}
        for _ in range(self.steps):
            obs = self.td["observation"]
            raw = torch.normal(self.actor(obs), self.log_std.exp().expand(obs.shape[0], 1))
            rows["obs"].append(obs)
            rows["raw"].append(raw)
            rows["logp"].append(self.log_prob(obs, raw))
            out, self.td = self.env.step_and_maybe_reset(self.td.set("action", self.omega * torch.tanh(raw)))
            nxt = out["next"]
            terminated = nxt["terminated"].squeeze(-1)
            rows["reward"].append(nxt["reward"].squeeze(-1))
            rows["done"].append(nxt["done"].squeeze(-1))
            # Bootstrap from V(s') unless the episode terminated (a truncated one continues in expectation).
            rows["next_value"].append(self.critic(nxt["observation"]).squeeze(-1) * ~terminated)
        return {k: torch.stack(v) for k, v in rows.items()}  # [T, N, ...]

    @torch.no_grad()
    def advantages(self, batch: dict[str, torch.Tensor]) -> None:
        value = self.critic(batch["obs"]).squeeze(-1)
        gamma, lmbda = self.algo.gamma, self.algo.lmbda
        delta = batch["reward"] + gamma * batch["next_value"] - value
        advantage, running = torch.empty_like(delta), torch.zeros_like(delta[0])
        for t in range(delta.shape[0] - 1, -1, -1):
            running = delta[t] + gamma * lmbda * ~batch["done"][t] * running
            advantage[t] = running
        batch["advantage"], batch["target"] = advantage, advantage + value

    def minibatch_loss(self, obs: torch.Tensor, raw: torch.Tensor, logp: torch.Tensor, advantage: torch.Tensor,
                       target: torch.Tensor) -> torch.Tensor:
        """The clipped surrogate plus the weighted value loss of one minibatch (advantages normalised in it)."""
        algo = self.algo
        advantage = (advantage - advantage.mean()) / (advantage.std() + 1e-8)
        ratio = (self.log_prob(obs, raw) - logp).exp()
        clipped = ratio.clamp(1 - algo.clip_epsilon, 1 + algo.clip_epsilon)
        policy_loss = -torch.min(ratio * advantage, clipped * advantage).mean()
        value_loss = (self.critic(obs).squeeze(-1) - target).pow(2).mean()
        return policy_loss + algo.critic_coeff * value_loss

    def update(self, batch: dict[str, torch.Tensor]) -> float:
        algo = self.algo
        flat = {k: v.flatten(0, 1) for k, v in batch.items()}
        parameters = [p for group in self.optimizer.param_groups for p in group["params"]]
        total = torch.zeros((), device=self.device)
        for _ in range(algo.epochs):
            for index in torch.randperm(algo.frames_per_batch, device=self.device).split(algo.minibatch_size):
                loss = self.loss(*(flat[key][index] for key in ("obs", "raw", "logp", "advantage", "target")))
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm)
                self.optimizer.step()
                total += loss.detach()
        return float(total)  # one host sync per batch

    def train(self, total_frames: int) -> dict[str, float]:
        """Collect / advantage / update until ``total_frames``; wall seconds per phase and frames run."""
        seconds = dict.fromkeys(("collect", "advantage", "update"), 0.0)
        frames = 0
        while frames < total_frames:
            start = self.clock()
            batch = self.collect()
            middle = self.clock()
            self.advantages(batch)
            after = self.clock()
            self.update(batch)
            seconds["collect"] += middle - start
            seconds["advantage"] += after - middle
            seconds["update"] += self.clock() - after
            frames += self.algo.frames_per_batch
        return {**seconds, "frames": frames}
