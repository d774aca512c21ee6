"""Flying where there is no map (issue #33): policies on sensed maps at each prior share of ``bench/study/sensed.yaml``,
beside hybrid A* with the whole map and the replanning hybrid A* with the same sensor.

    python -m bench.study.sensed [--runs heldout:prior_0 heldout:prior_half moving:prior_0 DIR:prior_0 ...]
        [--checkpoints generalist_sensed generalist_distilled] [--episodes 100] [--planner-episodes 4]
        [--jobs 2] [--section sensed] [--no-write]

Each run is one ``python -m uav_rl.benchmark`` of every checkpoint on one suite under one condition (its overrides
on the command line), from the benchmark's seeded headings; the benchmark flies, for the first ``--planner-episodes``
successful episodes of each map, the full-knowledge hybrid A* and the replanning hybrid A* (sensed conditions) from
the same heading. The table pools the maps of a suite: the mean success and how many maps reach 97.5 %, path /
lower bound, path / full-knowledge hybrid A*, path / replanning hybrid A* (where both arrived) and the replanning
search's own success, the share of the map discovered, the policy's decision time (its shield included, batched
over a map's episodes) against the replanning search's mean time per replan, and the share of decisions shielded.
Writes section ``--section`` on docs/studies/sensed-maps.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import yaml

from bench.common import STUDIES, display_name, fmt, publish

PAGE = STUDIES / "sensed-maps.md"
CONDITIONS_FILE = Path(__file__).with_suffix(".yaml")


def conditions() -> dict[str, dict[str, Any]]:
    """The study's conditions: name -> {label, overrides}."""
    return yaml.safe_load(CONDITIONS_FILE.read_text())


def benchmark(suite: str, condition: str, checkpoints: list[str], episodes: int, planner_episodes: int,
              out: Path) -> dict[str, Any]:
    """One benchmark run of ``checkpoints`` on ``suite`` under ``condition``: its benchmark.json."""
    overrides = [f"{key}={'null' if value is None else value}"
                 for key, value in conditions()[condition]["overrides"].items()]
    run_dir = out / f"{Path(suite).name}-{condition}"
    command = [sys.executable, "-m", "uav_rl.benchmark", f"checkpoint=[{','.join(checkpoints)}]", f"suite={suite}",
               f"episodes={episodes}", f"planner_episodes={planner_episodes}", *overrides,
               f"hydra.run.dir={run_dir}"]
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    report: dict[str, Any] = json.loads((run_dir / "benchmark.json").read_text())
    print(f"{Path(suite).name} · {condition}: done", flush=True)
    return report


def row(suite: str, label: str, run: dict[str, Any]) -> str:
    mean = run["mean"]
    replan = mean.get("replan_time_mean_s")
    replanned = [m["replan_time_max_s"] for m in run["maps"] if m.get("replan_time_max_s") is not None]
    timing = (f"{fmt(mean.get('decision_time_ms'), '.1f')} / {fmt(replan, '.0f', 1e3)} "
              f"(max {fmt(max(replanned) if replanned else None, '.0f', 1e3)})")
    return (f"| {Path(suite).name} | {label} | {display_name(run['checkpoint'])} | "
            f"{fmt(mean['success_rate'], '.1f', 100)} ({mean['maps_at_97_5']}/{mean['maps']}) | "
            f"{fmt(mean.get('path_ratio_lower_bound'), '.3f')} | {fmt(mean.get('path_ratio_planner'), '.3f')} | "
            f"{fmt(mean.get('path_ratio_replanner'), '.3f')} | {fmt(mean.get('replanner_success_rate'), '.1f', 100)} | "
            f"{fmt(mean.get('discovered'), '.1f', 100)} | {timing} | {fmt(mean.get('shield_rate'), '.1f', 100)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    known = conditions()
    parser.add_argument("--runs", nargs="*", default=["heldout:prior_0", "heldout:prior_half", "heldout:full",
                                                       "moving:prior_0"],
                        help="SUITE:CONDITION pairs (a suite: heldout, moving or a directory of maps)")
    parser.add_argument("--checkpoints", nargs="*", default=["generalist_sensed", "generalist_distilled"])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--planner-episodes", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--section", default="sensed")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    runs = [tuple(pair.rsplit(":", 1)) for pair in args.runs]
    unknown = sorted({condition for _, condition in runs} - set(known))
    if unknown:
        raise SystemExit(f"--runs: conditions {unknown} not in {CONDITIONS_FILE.name} ({sorted(known)})")
    with tempfile.TemporaryDirectory(prefix="sensed-study-") as scratch, ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(benchmark, suite, condition, args.checkpoints, args.episodes, args.planner_episodes,
                               Path(scratch)) for suite, condition in runs]
        reports = [future.result() for future in futures]

    lines = [f"### {', '.join(display_name(c) for c in args.checkpoints)} on sensed maps", "",
             "| suite | condition | policy | success % (maps ≥ 97.5 %) | path / bound | path / hybrid A* | "
             "path / replanning A* | replanning A* success % | discovered % | decision ms / replan ms | shielded % |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (suite, condition), report in zip(runs, reports, strict=True):
        lines += [row(suite, known[condition]["label"], run) for run in report["checkpoints"]]
    lines += ["", f"{args.episodes} episodes per map from the benchmark's seeded headings, means over the suite's maps; "
              f"hybrid A* (the whole map) and the replanning hybrid A* (the same lidar, replanned when a new cell "
              f"blocks its plan) from the headings of each map's first {args.planner_episodes} successful episodes; "
              "path / replanning A* where both arrived. Decision ms: the policy's wall time per UAV-decision, its "
              "shield included, batched over a map's episodes; replan ms: the replanning search's mean time per "
              "search after its first (max: the slowest on any map)."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
