"""What the lookahead shield costs per decision: the shipped generalist (``generalist``) flown with and without it.

    python bench/shield_cost.py [--maps 14_dense 19_trap 00_sparse] [--sizes 1 100] [--repeats 3] [--no-write]

Times ``run_episodes`` (one deterministic episode per UAV, ``--sizes`` UAVs at once) on held-out maps, with the
plain policy and inside ``uav_rl.planners.shield.Shield``, interleaved, best of ``--repeats``; reports ms per
decision (the env step included) and the share of decisions the shield changed. Writes docs/PERFORMANCE.md
section shield-cost.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import write_section

from uav_rl import build
from uav_rl.benchmark import SUITES_DIR
from uav_rl.checkpoint import load_checkpoint, resolve_checkpoint
from uav_rl.evaluation import run_episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["14_dense", "19_trap", "00_sparse"],
                        help="maps of the held-out suite")
    parser.add_argument("--sizes", nargs="+", type=int, default=[1, 100])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    state = load_checkpoint(resolve_checkpoint("generalist"))  # the section's subject since it was first measured
    lines = ["### The lookahead shield's cost (the shipped generalist, one deterministic episode per UAV, "
             f"best of {args.repeats})", "",
             "| map | UAVs | plain ms / decision | shielded ms / decision | ratio | decisions changed |",
             "|---|---|---|---|---|---|"]
    for name in args.maps:
        path = SUITES_DIR / "heldout" / f"{name}.yaml"
        if not path.is_file():
            raise SystemExit(f"--maps {name!r}: no such map in {SUITES_DIR / 'heldout'}")
        for size in args.sizes:
            config = build.stored_config(state)
            config.env.map = str(path)
            best, changed = {False: float("inf"), True: float("inf")}, 0.0
            for _ in range(args.repeats):
                for shield in (False, True):
                    env, policy = build.policy_for(state, config, num_envs=size, seed=20_000, device=torch.device("cpu"),
                                                   shield=shield)
                    start = time.perf_counter()
                    results = run_episodes(env, policy)
                    elapsed = time.perf_counter() - start
                    decisions = max(int(results.steps.max()), 1)  # the batch steps until its slowest UAV is done
                    best[shield] = min(best[shield], elapsed / decisions * 1e3)
                    if shield:
                        changed = results.metrics()["shield_rate"]
            lines.append(f"| {name} | {size} | {best[False]:.2f} | {best[True]:.2f} | {best[True] / best[False]:.2f}x | "
                         f"{100 * changed:.2f} % |")
            print(lines[-1], flush=True)
    body = "\n".join(lines) + ("\n\nA decision is one env step of the whole batch with its policy forward; the "
                               "shield checks every running UAV's yaw rate with 5 rollouts of 4 decisions, and "
                               "searches 9 x 5 more only for the UAVs whose own yaw rate fails.")
    if not args.no_write:
        write_section("shield-cost", body)


if __name__ == "__main__":
    main()
