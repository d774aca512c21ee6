"""What the lookahead shield and the refiner cost per decision: the shipped generalist (``generalist``) flown plain,
in the shield and in the refiner.

    python -m bench.perf.shield_cost [--maps 14_dense 19_trap 00_sparse] [--sizes 1 100] [--repeats 3] [--no-write]

Times ``run_episodes`` (one deterministic episode per UAV, ``--sizes`` UAVs at once) on held-out maps, with the
plain policy, inside ``uav_rl.planners.shield.Shield`` and inside it with the ``Refiner`` (``refine=true``, its
default slack), interleaved, best of ``--repeats``; reports ms per decision (the env step included) and the share
of decisions the shield and the refiner changed. Writes docs/PERFORMANCE.md
section shield-cost.
"""

from __future__ import annotations

import argparse
import time

import torch

from bench.common import write_section
from uav_rl import build, flight
from uav_rl.benchmark import SUITES_DIR
from uav_rl.checkpoint import load_policy
from uav_rl.evaluation import run_episodes

# The ways each map is flown: (shield, refine) of uav_rl.flight.flight_policy (the refiner keeps the shield's test).
WAYS = {"plain": (False, False), "shielded": (True, False), "refined": (False, True)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["14_dense", "19_trap", "00_sparse"],
                        help="maps of the held-out suite")
    parser.add_argument("--sizes", nargs="+", type=int, default=[1, 100])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    record = load_policy("generalist")  # the section's subject since it was first measured
    lines = ["### The lookahead shield's and the refiner's cost (the shipped generalist, one deterministic episode per "
             f"UAV, best of {args.repeats})", "",
             "| map | UAVs | plain ms / decision | shielded ms / decision | ratio | decisions changed | "
             "refined ms / decision | ratio | decisions changed |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name in args.maps:
        path = SUITES_DIR / "heldout" / f"{name}.yaml"
        if not path.is_file():
            raise SystemExit(f"--maps {name!r}: no such map in {SUITES_DIR / 'heldout'}")
        for size in args.sizes:
            flown = record.with_changes({"env.map": str(path)})
            best, changed = dict.fromkeys(WAYS, float("inf")), dict.fromkeys(WAYS, 0.0)
            for _ in range(args.repeats):
                for way, (shield, refine) in WAYS.items():
                    env = build.make_env(flown.config, num_envs=size, seed=20_000, device=torch.device("cpu"))
                    policy = flight.flight_policy(flight.load_actor(flown, env), env, shield=shield, refine=refine)
                    start = time.perf_counter()
                    results = run_episodes(env, policy)
                    elapsed = time.perf_counter() - start
                    decisions = max(int(results.steps.max()), 1)  # the batch steps until its slowest UAV is done
                    best[way] = min(best[way], elapsed / decisions * 1e3)
                    changed[way] = results.metrics().get("shield_rate", 0.0)
            plain = best["plain"]
            lines.append(f"| {name} | {size} | {plain:.2f} | "
                         + " | ".join(f"{best[way]:.2f} | {best[way] / plain:.2f}x | {100 * changed[way]:.2f} %"
                                      for way in ("shielded", "refined")) + " |")
            print(lines[-1], flush=True)
    body = "\n".join(lines) + ("\n\nA decision is one env step of the whole batch with its policy forward; the "
                               "shield checks every running UAV's yaw rate with 5 rollouts of 4 decisions, and "
                               "searches 9 x 5 more only for the UAVs whose own yaw rate fails; the refiner flies "
                               "18 x 5 rollouts of 5 decisions for every running UAV and samples the field after "
                               "4 of them.")
    if not args.no_write:
        write_section("shield-cost", body)


if __name__ == "__main__":
    main()
