"""Hybrid-A* reference paths on the built-in maps, from evenly spaced initial headings.

    python -m bench.study.planner_reference [--maps simple mixed dense] [--headings 8]

Writes the table to section planner-reference on the docs page that holds it (a new one on
docs/studies/planner.md) and prints it.
"""

from __future__ import annotations

import argparse
import math
import statistics

import torch

from bench.common import STUDIES, write_section
from uav_rl.env import BUILTIN_MAPS
from uav_rl.planners import PlannerConfig, plan

PAGE = STUDIES / "planner.md"
"""Where this module's section goes when no docs page holds it yet."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=["simple", "mixed", "dense"])
    parser.add_argument("--headings", type=int, default=8, help="initial headings k * 2π / H")
    parser.add_argument("--batch-size", type=int, default=PlannerConfig.batch_size)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    lines = ["| map | headings | found | path length m (mean, min-max) | straight line to goal edge m | plan time s (median) |",
             "|---|---|---|---|---|---|"]
    for name in args.maps:
        spec = BUILTIN_MAPS[name]
        results = [plan(spec, initial_heading=2 * math.pi * i / args.headings,
                        config=PlannerConfig(batch_size=args.batch_size)) for i in range(args.headings)]
        lengths = [r.path_length for r in results if r.success]
        straight = math.dist(spec.start, spec.goal) - spec.goal_radius
        found = f"{len(lengths)}/{len(results)}"
        length = f"{statistics.mean(lengths):.1f} ({min(lengths):.0f}-{max(lengths):.0f})" if lengths else "–"
        time_s = statistics.median(r.plan_time_s for r in results)
        lines.append(f"| {name} | {args.headings} | {found} | {length} | {straight:.1f} | {time_s:.2f} |")
        print(lines[-1], flush=True)
    body = ("### Hybrid-A* reference (yaw rates {-1, -0.5, 0, 0.5, 1} rad/s, 4 m x 4 m x 7.5° bins, "
            f"batch {args.batch_size}; path length = 15 m x decisions)\n\n" + "\n".join(lines))
    print(body)
    if not args.no_write:
        write_section("planner-reference", body, path=PAGE)


if __name__ == "__main__":
    main()
