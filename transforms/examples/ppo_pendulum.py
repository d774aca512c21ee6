"""PPO on Pendulum with GAE or with torchrl-fd's FrequencyDecompositionReturn: the swap an existing script makes.

    python transforms/examples/ppo_pendulum.py --estimator gae
    python transforms/examples/ppo_pendulum.py --estimator fd --weights sqrt --critic per_segment

In the shape of TorchRL's sota-implementations/ppo (a collector, the advantage on the whole batch, minibatch
epochs of ClipPPOLoss), on torchrl's pure-torch ``PendulumEnv`` (Pendulum-v1's dynamics; no gym needed).
Only the lines marked ``# FD`` differ between the two estimators. Defaults: 100k frames, ~2-3 min on one
CPU core; Pendulum rewards are in [-16.3, 0] per step, within the capacity 63 of k = 2, M = 6. The
hyper-parameters are not tuned: at 100k frames neither estimator has learned to swing up yet (seed 0: GAE
-1362, FD -1338 over the last three episodes).
"""

from __future__ import annotations

import argparse
import time

import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import CatTensors, Compose, RewardSum, StepCounter, TransformedEnv, UnsqueezeTransform
from torchrl.envs.custom import PendulumEnv
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

import torchrl_fd as fd


def make_env(max_steps: int) -> TransformedEnv:
    return TransformedEnv(
        PendulumEnv(),
        Compose(
            UnsqueezeTransform(dim=-1, in_keys=["th", "thdot"], in_keys_inv=["th", "thdot"]),
            CatTensors(in_keys=["th", "thdot"], out_key="observation", del_keys=False),
            StepCounter(max_steps=max_steps),  # truncation: both estimators bootstrap through it
            # Name the raw reward: with fd.FrequencyDecomposition in the chain as well, RewardSum would
            # otherwise also sum the [..., M] fd_reward (put the FD transform after RewardSum, or name it).
            RewardSum(in_keys=["reward"]),
        ),
    )


def mlp(out: int, width: int = 64) -> nn.Module:
    return nn.Sequential(nn.LazyLinear(width), nn.Tanh(), nn.Linear(width, width), nn.Tanh(), nn.Linear(width, out))


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estimator", choices=("gae", "fd"), default="fd")
    parser.add_argument("--k", type=float, default=2.0)
    parser.add_argument("--num-segments", type=int, default=6)
    parser.add_argument("--weights", default="sqrt", help="uniform | geometric | sqrt")
    parser.add_argument("--critic", choices=fd.CRITIC_MODES, default="shared")
    parser.add_argument("--frames", type=int, default=100_000)
    parser.add_argument("--frames-per-batch", type=int, default=2048)
    parser.add_argument("--minibatch", type=int, default=256)
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)

    env = make_env(max_steps=200)
    env.set_seed(args.seed)
    actor = ProbabilisticActor(
        TensorDictModule(nn.Sequential(mlp(2), NormalParamExtractor()), ["observation"], ["loc", "scale"]),
        in_keys=["loc", "scale"], distribution_class=TanhNormal, return_log_prob=True,
        distribution_kwargs={"low": -2.0, "high": 2.0}, spec=env.action_spec,
    )
    heads = args.num_segments if args.estimator == "fd" and args.critic == "per_segment" else 1  # FD
    critic = ValueOperator(mlp(heads), in_keys=["observation"])
    actor(env.reset())  # initialise the lazy layers
    critic(env.reset())

    if args.estimator == "fd":  # FD: the estimator, with GAE's keywords plus the decomposition's
        estimator = fd.FrequencyDecompositionReturn(
            gamma=0.99, lmbda=0.95, value_network=critic, k=args.k, num_segments=args.num_segments,
            weights=args.weights, critic=args.critic, warn_saturation=0.01,
        )
    else:
        estimator = GAE(gamma=0.99, lmbda=0.95, value_network=critic)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.0, critic_coeff=0.5)
    loss.make_value_estimator(estimator)  # FD (or GAE): an instance, its keys kept as they are
    optimizer = torch.optim.Adam(loss.parameters(), lr=3e-4)
    buffer = ReplayBuffer(storage=LazyTensorStorage(args.frames_per_batch),
                          sampler=SamplerWithoutReplacement(), batch_size=args.minibatch)
    collector = Collector(env, actor, frames_per_batch=args.frames_per_batch, total_frames=args.frames,
                          auto_register_policy_transforms=False)  # the policy is stateless: no InitTracker

    start, frames, returns = time.perf_counter(), 0, []
    for batch in collector:
        frames += batch.numel()
        with torch.no_grad():
            estimator(batch)  # on the whole [T] batch, never on flattened minibatches
        buffer.empty()
        buffer.extend(batch.reshape(-1))
        for _ in range(args.epochs * (args.frames_per_batch // args.minibatch)):
            out = loss(buffer.sample())
            (out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]).backward()
            nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
            optimizer.step()
            optimizer.zero_grad()
        collector.update_policy_weights_()
        done = batch["next", "done"].squeeze(-1)
        if done.any():
            returns.append(float(batch["next", "episode_reward"][done].mean()))
            print(f"{frames:>7d} frames  episode return {returns[-1]:8.1f}  ({time.perf_counter() - start:.0f} s)",
                  flush=True)
    collector.shutdown()
    final = sum(returns[-3:]) / len(returns[-3:]) if returns else float("nan")
    print(f"{args.estimator}: last episode returns {final:.1f} after {frames} frames")
    return {"frames": frames, "final_return": final}


if __name__ == "__main__":
    main()
