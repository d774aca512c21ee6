"""What the replanning hybrid A* of sensed maps costs and flies, against hybrid A* handed the whole map (issue #33).

    python -m bench.perf.sensed_replan [--maps 00_sparse 01_sparse 06_medium 07_medium 12_dense 13_dense 18_trap
        19_trap] [--headings 4] [--resolution 5] [--margin 10] [--no-write]

On held-out maps, from ``--headings`` initial headings k * 2π / H: hybrid A* on the true map (one search: its time
and path length, the optimum reference), and ``PlannerPilot(mode="sensed")`` flown once through
``UAVEnv(map_knowledge="sensed")`` (prior 0, the default mapping lidar, a known grid of ``--resolution`` m: the
shipped planner's field resolution): its success, its flown path against the full-knowledge one from the same
heading, its replans and their times (from building the known map's boxes to the new plan), and the time of the
test of a plan against a grown map (``--margin``: the search's ``planner.sensed_margin``). One UAV, one torch thread. Writes section sensed-replan of
docs/guide/sensed-planner.md.
"""

from __future__ import annotations

import argparse
import math
import statistics
from dataclasses import dataclass

import torch

from bench.common import DOCS, write_section
from uav_rl.benchmark import SUITES_DIR
from uav_rl.env import UAVEnv, load_map
from uav_rl.env.maps import MapSpec
from uav_rl.evaluation import run_episodes
from uav_rl.planners import PlannerConfig, PlannerPilot, plan

PAGE = DOCS / "guide" / "sensed-planner.md"
MAPS = ["00_sparse", "01_sparse", "06_medium", "07_medium", "12_dense", "13_dense", "18_trap", "19_trap"]


@dataclass
class Flight:
    """One heading on one map: the full-knowledge search and the sensed flight."""

    full_time_s: float
    full_length: float | None
    success: bool
    collision: bool
    length: float | None
    replans: int
    replan_times_s: list[float]
    check_times_s: list[float]
    failures: int


def fly(spec: MapSpec, heading: float, *, resolution: float, planner: PlannerConfig) -> Flight:
    """The full-knowledge plan and the replanning search's flight from ``heading``."""
    env = UAVEnv(spec, 1, seed=0, initial_heading=heading, observation="sensor", map_knowledge="sensed",
                 sensing={"resolution": resolution})
    full = plan(spec, initial_heading=heading, env_config=env.config, config=planner)
    pilot = PlannerPilot(env.layout, env.config, mode="sensed", planner=planner)
    results = run_episodes(env, pilot)
    stats = pilot.stats
    success = bool(results.success[0])
    return Flight(full.plan_time_s, full.path_length, success, bool(results.collision[0]),
                  float(results.path_length[0]) if success else None, len(stats.replan_times_s),
                  list(stats.replan_times_s), list(stats.check_times_s), stats.failures)


def row(name: str, flights: list[Flight]) -> str:
    """One table row over a map's headings (or all of them)."""
    n = len(flights)
    ratios = [f.length / f.full_length for f in flights if f.length is not None and f.full_length]
    replans = [t for f in flights for t in f.replan_times_s]
    checks = [t for f in flights for t in f.check_times_s]
    full = [f.full_time_s for f in flights]
    ratio = f"{statistics.fmean(ratios):.3f}" if ratios else "–"

    def ms(times: list[float], pick: str) -> str:
        if not times:
            return "–"
        return f"{1e3 * (statistics.fmean(times) if pick == 'mean' else max(times)):.0f}"

    return (f"| {name} | {sum(f.full_length is not None for f in flights)}/{n} | {ms(full, 'mean')} | {ms(full, 'max')} "
            f"| {sum(f.success for f in flights)}/{n} | {sum(f.collision for f in flights)} "
            f"| {ratio} | {statistics.fmean(f.replans for f in flights):.1f} "
            f"| {ms(replans, 'mean')} | {ms(replans, 'max')} | {ms(checks, 'mean')} "
            f"| {sum(f.failures for f in flights)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", nargs="+", default=MAPS, help="maps of the held-out suite")
    parser.add_argument("--headings", type=int, default=4, help="initial headings k * 2π / H")
    parser.add_argument("--resolution", type=float, default=5.0, help="the known grid's cell size, m")
    parser.add_argument("--margin", type=float, default=PlannerConfig.sensed_margin,
                        help="planner.sensed_margin, m (a value other than the default writes nothing)")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    planner = PlannerConfig(sensed_margin=args.margin)
    lines = [f"### Replanning hybrid A* on sensed maps against hybrid A* on the whole map ({args.headings} headings a "
             f"map, prior 0, {args.resolution:g} m cells, sensed_margin {planner.sensed_margin:g} m)", "",
             "| map | full: found | full: plan ms (mean) | (max) | sensed: success | collisions | path / full "
             "| replans a flight | replan ms (mean) | (max) | blocked test ms (mean) | failed searches |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    every: list[Flight] = []
    for name in args.maps:
        path = SUITES_DIR / "heldout" / f"{name}.yaml"
        if not path.is_file():
            raise SystemExit(f"--maps {name!r}: no such map in {SUITES_DIR / 'heldout'}")
        spec = load_map(path)
        assert isinstance(spec, MapSpec)
        flights = [fly(spec, 2 * math.pi * k / args.headings, resolution=args.resolution, planner=planner)
                   for k in range(args.headings)]
        every += flights
        lines.append(row(name, flights))
        print(lines[-1], flush=True)
    lines.append(row("**all**", every))
    body = "\n".join(lines) + (
        "\n\npath / full: the sensed flight's path over the full-knowledge plan's from the same heading (headings "
        "where both reach the goal). A replan's time runs from building the known map's boxes, through the test "
        "that found the plan blocked, to the new plan; the blocked test runs after every decision that marked a "
        "new cell.")
    print(lines[-1])
    if not args.no_write and args.margin == PlannerConfig.sensed_margin:
        write_section("sensed-replan", body, path=PAGE)


if __name__ == "__main__":
    main()
