"""Flying where there is no map (issue #33): the shipped planner, the policy alone and hybrid A* on sensed maps at each
prior share of ``bench/study/sensed.yaml``.

    python -m bench.study.sensed [--suites heldout moving DIR ...] [--conditions prior_0 prior_half full]
        [--fliers planner policy replan] [--checkpoint NAME] [--episodes 100] [--replan-episodes 4]
        [--planner-episodes 4] [--jobs 2] [--section sensed] [--no-write]

The flights of ``bench.study.robustness`` (its ``fly``: the same seeded headings, pooled rows, the full-knowledge
hybrid A* as the path reference) under the sensed conditions, with two more columns: the share of the map's
obstacles known at the end of an episode, and the policy's decision time (its shield included, batched over the
map's episodes; ms per UAV-decision) beside the searches' mean and max time. ``replan`` is hybrid A* searched
again from the pose at every decision on the map the pilot is given (the whole map: it is the full-knowledge
reference flown in the env, not a sensed rival). Writes section ``--section`` on docs/studies/sensed-maps.md.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from bench.common import STUDIES, display_name, write_section
from bench.study.robustness import clearance_cell, fly, fmt

PAGE = STUDIES / "sensed-maps.md"
CONDITIONS_FILE = Path(__file__).with_suffix(".yaml")
FLIERS = {"planner": "shipped planner (its shield)", "policy": "policy alone", "replan": "hybrid A* replanned"}


def conditions() -> dict[str, dict[str, Any]]:
    """The study's conditions: name -> {label, overrides}."""
    return yaml.safe_load(CONDITIONS_FILE.read_text())


def cells(row: dict[str, Any]) -> str:
    shield = "–" if row["shield_rate"] is None else f"{100 * row['shield_rate']:.1f}"
    discovered = "–" if row["discovered"] is None else f"{100 * row['discovered']:.1f}"
    timing = (f"{row['decision_ms']:.2f}" if row["decision_ms"] is not None
              else f"search {fmt(row['search_mean_s'], '.3f')} s (max {fmt(row['search_max_s'], '.3f')})")
    return (f"{row['episodes']} | {100 * row['success']:.1f} | {100 * row['static_collision']:.1f} | "
            f"{100 * row['patrol_collision']:.1f} | {clearance_cell(row['static'])} | "
            f"{fmt(row['path_ratio_planner'])} | {discovered} | {timing} | {shield}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suites", nargs="*", default=["heldout", "moving"])
    known = conditions()
    parser.add_argument("--conditions", nargs="*", default=list(known))
    parser.add_argument("--fliers", nargs="*", default=["planner", "policy"], choices=list(FLIERS))
    parser.add_argument("--checkpoint", default="generalist_distilled", help="a shipped name, checkpoint or run dir")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per map of the planner and the policy")
    parser.add_argument("--replan-episodes", type=int, default=4)
    parser.add_argument("--planner-episodes", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--section", default="sensed")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    unknown = sorted(set(args.conditions) - set(known))
    if unknown:
        raise SystemExit(f"--conditions {unknown}: not in {CONDITIONS_FILE.name} ({sorted(known)})")
    episodes = {"planner": args.episodes, "policy": args.episodes, "replan": args.replan_episodes}
    jobs = [(s, c, f) for s in args.suites for c in args.conditions for f in args.fliers]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {job: pool.submit(fly, args.checkpoint, *job, episodes[job[2]], args.planner_episodes,
                                    known[job[1]]) for job in jobs}
        rows = {job: future.result() for job, future in futures.items()}

    lines = [f"### {display_name(args.checkpoint)} on sensed maps", "",
             "| suite | condition | flown by | episodes | success % | static hit % | patrol hit % | "
             "static clearance m (mean / p5 / min) | path / full-knowledge hybrid A* | discovered % | "
             "decision ms (or search s) | shielded % |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for suite, condition, flier in jobs:
        lines.append(f"| {Path(suite).name} | {known[condition]['label']} | {FLIERS[flier]} | "
                     f"{cells(rows[(suite, condition, flier)])} |")
    lines += ["", "Episodes pooled over the suite's maps, from the benchmark's seeded headings; path / hybrid A*: the "
              "flown length over the full-knowledge hybrid A*'s from the same heading, over the first "
              f"{args.planner_episodes} successful episodes of each map; discovered: the share of the map's obstacles "
              "known (a priori or seen by a beam) when the episode ended; decision ms: the policy's wall time per "
              "UAV-decision, its shield included, batched over a map's episodes."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section(args.section, body, path=PAGE)


if __name__ == "__main__":
    main()
