"""``python -m uav_rl.train``: PPO / FD-PPO on the UAV world, one visible loop.

collect -> advantage on the whole [N, T] batch -> minibatch epochs of ClipPPOLoss -> log, with
deterministic evaluation every ``eval.interval_frames`` and atomic checkpoints.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import RewardSum, TransformedEnv
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

import torchrl_fd as fd
from uav_rl import checkpoint as ckpt
from uav_rl.cli import run_app
from uav_rl.config import CONF_DIR, TrainConfig, register_configs
from uav_rl.env import UAVEnv
from uav_rl.evaluate import run_episodes
from uav_rl.interrupt import GracefulStop
from uav_rl.models import build_actor, build_critic, policy_scale
from uav_rl.run_logging import RunLogger, batch_metrics

register_configs()


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device={name!r}: CUDA is not available on this machine; use device=cpu or auto")
    return torch.device(name)


def make_env(cfg: TrainConfig, *, num_envs: int, seed: int, device: torch.device, reward_terms: bool = False) -> UAVEnv:
    """The UAV env described by ``cfg.env`` (every EnvConfig field passes through)."""
    return UAVEnv(cfg.env.map, num_envs, seed=seed, device=device, reward_terms=reward_terms, **cfg.env.env_fields())


def segment_weight_list(cfg: TrainConfig) -> Any:
    """``algo.weights`` as torchrl_fd understands it; ``sqrt`` (k^(j/2)) is our third scheme."""
    algo = cfg.algo
    if algo.weights == "sqrt":
        return [algo.k ** (j / 2) for j in range(algo.num_segments)]
    return algo.weights if isinstance(algo.weights, str) else [float(w) for w in algo.weights]


def build_advantage(cfg: TrainConfig, critic: torch.nn.Module):
    """GAE for ppo, FrequencyDecompositionReturn for fdppo."""
    algo = cfg.algo
    if algo.name == "ppo":
        return GAE(gamma=algo.gamma, lmbda=algo.lmbda, value_network=critic, average_gae=False)
    return fd.FrequencyDecompositionReturn(
        gamma=algo.gamma,
        lmbda=algo.lmbda,
        value_network=critic,
        k=algo.k,
        num_segments=algo.num_segments,
        weights=segment_weight_list(cfg),
        critic=algo.critic,
    )


# Phases of the loop timed into summary.json's phase_time_s (wall seconds; the final save is not included).
PHASES = ("collect", "advantage", "update", "eval", "log", "checkpoint")


class Interrupted(Exception):
    """Training stopped by a signal after writing its checkpoint."""

    def __init__(self, signum: int, checkpoint: Path, frames: int) -> None:
        super().__init__(
            f"stopped by signal {signum} at {frames} frames; checkpoint written to {checkpoint}. Resume with:\n"
            f"  python -m uav_rl.train <the same overrides> checkpoint.resume={checkpoint}"
        )
        self.signum = signum


class Trainer:
    """Holds the parts of one run; :meth:`run` is the loop."""

    def __init__(self, cfg: TrainConfig, run_dir: Path) -> None:
        self.cfg, self.run_dir = cfg, run_dir
        torch.set_num_threads(cfg.num_threads)
        torch.manual_seed(cfg.seed)
        self.device = resolve_device(cfg.device)
        algo = cfg.algo
        self.env = TransformedEnv(
            make_env(cfg, num_envs=cfg.env.num_envs, seed=cfg.seed, device=self.device, reward_terms=True),
            RewardSum(in_keys=["reward"], out_keys=["episode_reward"]),
        )
        self.eval_env = make_env(cfg, num_envs=cfg.eval.episodes, seed=cfg.seed + cfg.eval.seed_offset,
                                 device=self.device)
        self.actor = build_actor(self.env, algo).to(self.device)
        self.critic = build_critic(self.env, algo).to(self.device)
        self.advantage = build_advantage(cfg, self.critic)
        self.loss = ClipPPOLoss(
            self.actor,
            self.critic,
            clip_epsilon=algo.clip_epsilon,
            entropy_coeff=algo.entropy_coeff,
            critic_coeff=algo.critic_coeff,
            loss_critic_type="l2",
            normalize_advantage=algo.normalize_advantage,
        )
        # The loss would use this estimator if handed a batch without advantages; we call it ourselves
        # on the whole [N, T] batch (never on flattened minibatches, which GAE would read as one trajectory).
        self.loss.make_value_estimator(self.advantage)
        self.optimizer = torch.optim.Adam(
            [
                {"params": list(self.actor.parameters()), "lr": algo.lr_actor},
                {"params": list(self.critic.parameters()), "lr": algo.lr_critic},
            ],
            eps=1e-5,
        )
        self.buffer = ReplayBuffer(
            storage=LazyTensorStorage(algo.frames_per_batch, device=self.device),
            sampler=SamplerWithoutReplacement(),
            batch_size=algo.minibatch_size,
        )
        self.collector = Collector(
            self.env, self.actor, frames_per_batch=algo.frames_per_batch, total_frames=-1, device=self.device,
            auto_register_policy_transforms=False,
        )
        self.frames = 0
        self.next_eval = cfg.eval.interval_frames
        self.next_checkpoint = cfg.checkpoint.interval_frames
        self.history: list[dict[str, Any]] = []
        self.frames_to_target: int | None = None
        self.wall_time = 0.0
        self.phase_time = dict.fromkeys(PHASES, 0.0)  # wall seconds spent in each phase of the loop
        self.final_episodes = None
        self._started = time.perf_counter()
        self.logger = RunLogger(cfg, run_dir)
        if cfg.checkpoint.resume:
            self.restore(ckpt.load_checkpoint(cfg.checkpoint.resume))

    # ------------------------------------------------------------------ loop

    def run(self) -> dict[str, Any]:
        cfg, algo = self.cfg, self.cfg.algo
        bar = tqdm(total=cfg.total_frames, initial=self.frames, unit="f", disable=not cfg.progress,
                   dynamic_ncols=True, desc=f"{algo.name} {cfg.env.map}")
        started = self._started = time.perf_counter() - self.wall_time
        collect_start = time.perf_counter()
        with GracefulStop() as stop:
            summary = self._loop(bar, started, collect_start, stop)
        return summary

    def _loop(self, bar: tqdm, started: float, collect_start: float, stop: GracefulStop) -> dict[str, Any]:
        cfg = self.cfg
        for batch in self.collector:
            collect_time = time.perf_counter() - collect_start
            self.frames += batch.numel()

            phase = time.perf_counter()
            with torch.no_grad():
                self.advantage(batch)
            advantage_time = time.perf_counter() - phase

            phase = time.perf_counter()
            losses = self.update(batch)
            update_time = time.perf_counter() - phase
            self.schedule()
            self._add_phase_times(collect=collect_time, advantage=advantage_time, update=update_time)

            phase = time.perf_counter()
            metrics = batch_metrics(batch, cfg, losses)
            metrics.update(collect_fps=batch.numel() / collect_time, update_fps=batch.numel() / update_time,
                           advantage_time_s=advantage_time)
            log_time = time.perf_counter() - phase
            if self.frames >= self.next_eval or self.frames >= cfg.total_frames:
                phase = time.perf_counter()
                metrics.update(self.evaluate())
                self._add_phase_times(eval=time.perf_counter() - phase)
                while self.next_eval <= self.frames:  # a schedule of multiples, whatever the batch size
                    self.next_eval += cfg.eval.interval_frames
            phase = time.perf_counter()
            self.logger.log(metrics, self.frames)
            bar.update(batch.numel())
            bar.set_postfix(success=f"{self.history[-1]['success_rate']:.2f}" if self.history else "-",
                            train_success=f"{metrics.get('train/success_rate', float('nan')):.2f}",
                            fps=f"{metrics['collect_fps']:.0f}")
            self._add_phase_times(log=log_time + time.perf_counter() - phase)
            self.wall_time = time.perf_counter() - started
            if self.frames >= cfg.total_frames:
                break
            if stop.received is not None:
                bar.close()
                self.save()
                self.collector.shutdown()
                raise Interrupted(stop.received, self.run_dir / "checkpoints" / "last.pt", self.frames)
            if self.frames >= self.next_checkpoint:
                phase = time.perf_counter()
                self.save()
                self._add_phase_times(checkpoint=time.perf_counter() - phase)
                while self.next_checkpoint <= self.frames:
                    self.next_checkpoint += cfg.checkpoint.interval_frames
            collect_start = time.perf_counter()
        bar.close()
        self.save()
        self.collector.shutdown()
        summary = self.summary()
        ckpt.write_json(self.run_dir / "evaluations.json", {"evaluations": self.history})
        ckpt.write_json(self.run_dir / "summary.json", summary)
        self.logger.finish(self.history, self.final_episodes, self.eval_env)
        return summary

    def _add_phase_times(self, **seconds: float) -> None:
        for name, value in seconds.items():
            self.phase_time[name] += value

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """``algo.epochs`` passes of minibatch ClipPPOLoss steps over the batch."""
        algo = self.cfg.algo
        self.buffer.empty()
        self.buffer.extend(batch.reshape(-1))
        sums: dict[str, float] = {}
        steps = 0
        parameters = list(self.actor.parameters()) + list(self.critic.parameters())
        for _ in range(algo.epochs):
            for _ in range(algo.frames_per_batch // algo.minibatch_size):
                minibatch = self.buffer.sample()
                out = self.loss(minibatch)
                loss = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
                if not torch.isfinite(loss):
                    raise FloatingPointError(
                        f"non-finite loss at frame {self.frames} ({ {k: float(v.mean()) for k, v in out.items()} });"
                        f" the last good checkpoint is {self.run_dir / 'checkpoints' / 'last.pt'}"
                    )
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm)
                self.optimizer.step()
                steps += 1
                for key in ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx",
                            "clip_fraction", "explained_variance"):
                    if key in out.keys():
                        sums[key] = sums.get(key, 0.0) + float(out[key].detach().float().mean())
                sums["grad_norm"] = sums.get("grad_norm", 0.0) + float(grad_norm)
        return {f"train/{k}": v / max(steps, 1) for k, v in sums.items()}

    def schedule(self) -> None:
        """Learning-rate annealing and the template's std decay, both functions of frames."""
        algo, progress = self.cfg.algo, min(self.frames / self.cfg.total_frames, 1.0)
        if algo.anneal_lr:
            for group, base in zip(self.optimizer.param_groups, (algo.lr_actor, algo.lr_critic), strict=True):
                group["lr"] = base * max(1.0 - progress, 0.0)
        if algo.policy == "gaussian":
            decays = self.frames // algo.action_std_decay_frames
            std = max(algo.action_std_init - algo.action_std_decay * decays, algo.action_std_min)
            policy_scale(self.actor).set_std(std)

    def evaluate(self) -> dict[str, Any]:
        # Re-seeded every time: each evaluation flies the same initial headings (and random layouts), so
        # evaluations are comparable over training and a resumed run evaluates as the uninterrupted one.
        self.eval_env.set_seed(self.cfg.seed + self.cfg.eval.seed_offset)
        results = run_episodes(self.eval_env, self.actor)
        self.final_episodes = results
        metrics = results.metrics()
        elapsed = time.perf_counter() - self._started
        self.history.append({"frames": self.frames, "wall_time_s": round(elapsed, 2), **metrics})
        if self.frames_to_target is None and metrics["success_rate"] >= self.cfg.eval.target_success:
            self.frames_to_target = self.frames
        return {f"eval/{k}": v for k, v in metrics.items() if v is not None}

    # ------------------------------------------------------------------ state

    def summary(self) -> dict[str, Any]:
        last = self.history[-1]
        return {
            "algo": self.cfg.algo.name,
            "env": self.cfg.env.map,
            "seed": self.cfg.seed,
            "frames": self.frames,
            "wall_time_s": round(self.wall_time, 2),
            **{k: last[k] for k in ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate",
                                    "average_reward", "path_length", "episodes")},
            "frames_to_target": self.frames_to_target,
            "phase_time_s": {k: round(v, 3) for k, v in self.phase_time.items()},
        }

    def save(self) -> None:
        base_env = self.env.base_env
        state = {
            "config": OmegaConf.to_container(OmegaConf.structured(self.cfg)),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "frames": self.frames,
            "next_eval": self.next_eval,
            "next_checkpoint": self.next_checkpoint,
            "history": self.history,
            "frames_to_target": self.frames_to_target,
            "wall_time_s": self.wall_time,
            "phase_time_s": self.phase_time,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
            "env_rng": base_env._generator.get_state(),
            "env_random_state": base_env.random_state() if base_env.is_random else None,
            # The collector's carry-over tensordict is the state of every episode in flight (the env keeps
            # its state in the tensordict), so a resumed run continues those episodes exactly.
            "carrier": self.collector._carrier.clone(),
            "logger": self.logger.state_dict(),
        }
        ckpt.save_checkpoint(self.run_dir / "checkpoints" / "last.pt", state)

    def restore(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.frames, self.next_eval = state["frames"], state["next_eval"]
        self.next_checkpoint, self.history = state["next_checkpoint"], state["history"]
        self.frames_to_target, self.wall_time = state["frames_to_target"], state["wall_time_s"]
        self.phase_time.update(state.get("phase_time_s", {}))
        base_env = self.env.base_env
        self.collector._carrier.update(state["carrier"].to(self.device))
        torch.set_rng_state(state["torch_rng"])
        if state.get("cuda_rng") is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        base_env._generator.set_state(state["env_rng"])
        if state.get("env_random_state") is not None:
            base_env.load_random_state(state["env_random_state"])
        self.logger.load_state_dict(state.get("logger", {}))
        self.schedule()


def train(cfg: TrainConfig, run_dir: Path) -> dict[str, Any]:
    """Train with ``cfg``, writing every output under ``run_dir``; returns the summary.

    Raises:
        Interrupted: SIGTERM / SIGINT arrived; the checkpoint was written at the end of that batch.
    """
    return Trainer(cfg, run_dir).run()


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> None:
    try:
        code = run_app(cfg, TrainConfig, train)
    except Interrupted as stop:
        print(stop, file=sys.stderr)
        code = 128 + stop.signum  # the shell's convention for "ended by this signal"
    if code:
        sys.exit(code)


if __name__ == "__main__":
    main()
