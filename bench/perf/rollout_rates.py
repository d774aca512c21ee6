"""The child process of ``bench.perf.revision_throughput``: env steps/s of whichever ``uav_rl`` is importable.

    python bench/perf/rollout_rates.py --maps mixed dense --observations paper sensor --num-envs 1024 [--compile]

Prints one JSON line per (observation, map): the best of 3 ``env.rollout(200)`` at ``--num-envs``, one torch
thread. It imports only torch and ``uav_rl.env`` (nothing of ``bench``), so it runs against any revision's
``uav_rl``: the parent runs this file by its path with ``PYTHONPATH`` naming the tree to measure.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from uav_rl.env import UAVEnv

STEPS = 200


def measure(maps: list[str], observations: list[str], num_envs: int, compiled: bool) -> None:
    """One JSON line per (observation, map) on stdout."""
    torch.set_num_threads(1)
    for observation in observations:
        for name in maps:
            extra = {"compile": {"warmup": 4}} if compiled else {}
            env = UAVEnv(name, num_envs, seed=0, observation=observation, **extra)
            env.rollout(30, break_when_any_done=False)
            best = 0.0
            for _ in range(3):
                start = time.perf_counter()
                env.rollout(STEPS, break_when_any_done=False)
                best = max(best, num_envs * STEPS / (time.perf_counter() - start))
            print(json.dumps({"observation": observation, "map": name, "steps_per_s": best}), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", required=True)
    parser.add_argument("--observations", nargs="+", required=True)
    parser.add_argument("--num-envs", type=int, required=True)
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args()
    measure(args.maps, args.observations, args.num_envs, args.compile)


if __name__ == "__main__":
    main()
