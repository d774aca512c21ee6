"""The collector's per-step levers, one invocation: ms per 2048-frame batch of the training env and policy.

    python -m bench.perf.collector_levers [--rounds 4] [OVERRIDE ...]

TorchRL ``Collector`` options that could trim the per-step overhead around the env and the policy forward:
``track_traj_ids=False``, ``trust_policy=True``, ``use_buffers=True``, ``compile_policy=True`` (torch.compile of
the ProbabilisticActor), each alone against the trainer's collector, and the compiled env step
(``env.compile=true``) for scale. Collectors interleave over ``--rounds`` rounds of 3 batches after 2 warm-up
batches (compilation happens there); the best round of each is reported. Writes docs/PERFORMANCE.md (section
collector-levers).
"""

from __future__ import annotations

import argparse
import time

import torch
from torchrl.collectors import Collector

from bench.common import bench_config, write_section
from uav_rl import build
from uav_rl.models import build_actor

VARIANTS: dict[str, dict] = {
    "the trainer's collector": {},
    "track_traj_ids=False": {"track_traj_ids": False},
    "trust_policy=True": {"trust_policy": True},
    "use_buffers=True": {"use_buffers": True},
    "compile_policy=True": {"compile_policy": True},
    "env.compile=true (compiled env step)": {"env_compile": True},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cfg = bench_config("algo=ppo", *args.overrides)
    batches, warmup = {}, {}
    for name, options in VARIANTS.items():
        options = dict(options)
        env_cfg = bench_config("algo=ppo", *args.overrides, "env.compile=true") if options.pop("env_compile", False) else cfg
        env = build.make_training_env(env_cfg, torch.device("cpu"))
        actor = build_actor(env, cfg.algo)
        collector = Collector(env, actor, frames_per_batch=cfg.algo.frames_per_batch, total_frames=-1, device="cpu",
                              auto_register_policy_transforms=False, **options)
        batches[name] = iter(collector)
        start = time.perf_counter()
        next(batches[name])
        next(batches[name])
        warmup[name] = time.perf_counter() - start
    best = dict.fromkeys(VARIANTS, float("inf"))
    for _ in range(args.rounds):
        for name in VARIANTS:
            start = time.perf_counter()
            for _ in range(3):
                next(batches[name])
            best[name] = min(best[name], (time.perf_counter() - start) / 3 * 1e3)
    base = best["the trainer's collector"]
    steps = cfg.algo.frames_per_batch // cfg.env.num_envs
    lines = [f"| collector ({cfg.env.num_envs} envs x {steps} steps) | ms per batch | ms per env step | / the trainer's | "
             "first 2 batches s |", "|---|---|---|---|---|"]
    lines += [f"| {name} | {ms:.1f} | {ms / steps:.2f} | {ms / base:.2f}x | {warmup[name]:.1f} |" for name, ms in best.items()]
    body = (f"### Collector levers on `{cfg.env.map}` (random initial policy, best of {args.rounds} interleaved rounds)"
            "\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("collector-levers", body)


if __name__ == "__main__":
    main()
