"""Env steps/s through ``env.rollout`` for each map and batch size, one torch thread.

    python -m bench.perf.env_throughput [--sizes 1 64 1024 4096] [--maps simple mixed dense random] [--steps 200]
    python -m bench.perf.env_throughput --quick        # `make bench`: a one-minute pass, printed only

Writes the table to docs/PERFORMANCE.md (section env-throughput-<device>-<eager|compiled>) and prints it.
``--quick`` measures a subset (N = 64 and 1024 on mixed and random, sensor observation, 50 steps) and only prints
it: its numbers are not the section's settings, so it never rewrites the section.
"""

from __future__ import annotations

import argparse
import time

import torch

from bench.common import write_section
from uav_rl.env import UAVEnv


def measure(map_name: str, num_envs: int, steps: int, observation: str, device: str, *, compiled: bool,
            repeats: int = 3) -> float:
    """Best-of-``repeats`` steps/s of a random-action rollout with automatic partial resets."""
    extra = {"compile": {"warmup": 4}} if compiled else {}
    env = UAVEnv(map_name, num_envs, seed=0, observation=observation, device=device, **extra)
    env.rollout(20, break_when_any_done=False)  # warm-up (and compilation)
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        env.rollout(steps, break_when_any_done=False)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        best = max(best, num_envs * steps / (time.perf_counter() - start))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    parser.add_argument("--maps", nargs="+", default=["simple", "mixed", "dense", "random"])
    parser.add_argument("--observations", nargs="+", default=["paper", "sensor"])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--compile", action="store_true", help="TorchRL's compile={'warmup': 4} (torch.compile)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/ untouched")
    parser.add_argument("--quick", action="store_true", help="a one-minute pass (N = 64, 1024; mixed, random; sensor; "
                        "50 steps), printed only")
    args = parser.parse_args()
    if args.quick:  # what `make bench` runs
        args.sizes, args.maps, args.observations = [64, 1024], ["mixed", "random"], ["sensor"]
        args.steps, args.no_write = 50, True
    torch.set_num_threads(args.threads)

    rows = []
    for observation in args.observations:
        for map_name in args.maps:
            rates = [measure(map_name, n, args.steps, observation, args.device, compiled=args.compile)
                     for n in args.sizes]
            rows.append((observation, map_name, rates))
            print(observation, map_name, " ".join(f"{r:,.0f}" for r in rates), flush=True)
    header = "| observation | map | " + " | ".join(f"N={n}" for n in args.sizes) + " |"
    lines = [header, "|" + "---|" * (len(args.sizes) + 2)]
    lines += [f"| {o} | {m} | " + " | ".join(f"{r:,.0f}" for r in rates) + " |" for o, m, rates in rows]
    mode = "torch.compile (TorchRL `compile={'warmup': 4}`)" if args.compile else "eager"
    body = (f"### Env throughput, {mode}, {args.device} (steps/s through `env.rollout({args.steps})` with random "
            "actions and partial resets, best of 3)\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section(f"env-throughput-{args.device}-{'compiled' if args.compile else 'eager'}", body)


if __name__ == "__main__":
    main()
