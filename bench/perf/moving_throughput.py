"""Env steps/s with four patrols against the same map static, eager and compiled, in one invocation.

    python -m bench.perf.moving_throughput [--sizes 64 1024] [--compiled-sizes 1024] [--steps 200] [--no-compile] [--no-write]

Pairs: ``mixed`` / ``mixed_moving`` and ``dense`` / ``dense_moving`` (the same static obstacles plus four
patrols), sensor observation. Each moving map is measured twice: with ``observed_moving=4`` (what
``env=mixed_moving`` trains with: the 4 nearest patrols in the observation) and with 0 (rays only), so the
cost of the swept test and of the extra entries can be told apart. Repeats are interleaved (static, moving,
static, ...) and the best of each is kept, so machine drift hits both alike. Writes docs/PERFORMANCE.md
(section moving-throughput).
"""

from __future__ import annotations

import argparse
import time

import torch

from bench.common import write_section
from uav_rl.env import UAVEnv

PAIRS = (("mixed", "mixed_moving"), ("dense", "dense_moving"))
VARIANTS = (("static", None, 0), ("moving, 4 nearest observed", "moving", 4), ("moving, rays only", "moving", 0))


def rate(env: UAVEnv, steps: int) -> float:
    start = time.perf_counter()
    env.rollout(steps, break_when_any_done=False)
    return env.num_envs * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 1024])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--compiled-sizes", type=int, nargs="+", default=[1024],
                        help="batch sizes measured compiled too (compiling takes ~25 s per env)")
    parser.add_argument("--no-compile", action="store_true", help="eager only")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/ untouched")
    args = parser.parse_args()
    torch.set_num_threads(1)
    modes = [False] if args.no_compile else [False, True]
    lines = ["| mode | N | map | " + " | ".join(label for label, _, _ in VARIANTS) + " | moving / static |",
             "|---|---|---|" + "---|" * (len(VARIANTS) + 1)]
    for compiled in modes:
        for n in args.compiled_sizes if compiled else args.sizes:
            for static, moving in PAIRS:
                extra = {"compile": {"warmup": 4}} if compiled else {}
                envs = [UAVEnv(static if kind is None else moving, n, seed=0, observation="sensor",
                               observed_moving=k, **extra) for _, kind, k in VARIANTS]
                for env in envs:
                    env.rollout(20, break_when_any_done=False)  # warm-up (and compilation)
                best = [0.0] * len(envs)
                for _ in range(args.repeats):
                    for i, env in enumerate(envs):
                        best[i] = max(best[i], rate(env, args.steps))
                mode = "compiled" if compiled else "eager"
                row = (f"| {mode} | {n} | {static} | " + " | ".join(f"{b:,.0f}" for b in best)
                       + f" | {best[1] / best[0]:.2f} (rays only {best[2] / best[0]:.2f}) |")
                lines.append(row)
                print(row, flush=True)
    body = ("### Moving obstacles: env steps/s, four patrols against the same map static (sensor observation, "
            f"`env.rollout({args.steps})` with random actions and partial resets, best of {args.repeats} interleaved)"
            "\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("moving-throughput", body)


if __name__ == "__main__":
    main()
