"""The lookahead as a local planner: policies flown inside the shield and inside the refiner, side by side.

    python -m bench.study.refine_suite [--suites heldout paper] [--checkpoints generalist_shielded] [--slacks 3 0]
        [--runs 'multirun/study/paper_paths_shielded/*'] [--episodes 100] [--planner-episodes 4]
        [--jobs 2] [--section refine] [--no-write]

Each checkpoint flies every map of each suite (``uav_rl.benchmark``'s flights: ``--episodes`` deterministic
episodes per map from seeded headings, the first ``--planner-episodes`` successful ones against hybrid A* from the
same heading) three ways: inside the lookahead shield (``shield=true``), and inside the refiner
(``refine=true``) with each ``--slacks`` value. ``--runs``: training run dirs of per-map policies (e.g. a
``paper_paths_*`` stage), each flown on its own paper map the same ways and summed up per map over the runs.
Writes section ``--section`` on the docs page that holds it (a new one on docs/studies/planner.md).
"""

from __future__ import annotations

import argparse
import glob
import tempfile
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import torch

from bench.common import STUDIES, display_name, fmt, publish
from uav_rl.benchmark import SUITES_DIR, benchmark_checkpoint, suite_maps
from uav_rl.checkpoint import load_policy
from uav_rl.config import BenchmarkConfig

PAGE = STUDIES / "planner.md"
"""Where this module's section goes when no docs page holds it yet."""

HEADER = ("| {what} | policy | flown | success % | maps ≥ 97.5 % | path / bound | path / hybrid A*{spread} | SPL | "
          "decisions changed |")


def modes(slacks: list[float]) -> list[tuple[str, dict[str, Any]]]:
    """The ways each policy is flown: (label, BenchmarkConfig fields)."""
    return [("shield", {"shield": True}),
            *((f"refine, slack {slack:g} m", {"refine": True, "refine_slack": slack}) for slack in slacks)]


def fly(source: str, suite: str, settings: list[tuple[str, dict[str, Any]]], episodes: int,
        planner_episodes: int) -> list[tuple[str, dict[str, Any]]]:
    """One checkpoint on one suite, every way (one process: hybrid A*'s searches are memoised across the ways)."""
    torch.set_num_threads(1)
    maps = suite_maps(suite)
    record = load_policy(source)
    rows = []
    for label, fields in settings:
        cfg = BenchmarkConfig(episodes=episodes, planner_episodes=planner_episodes, **fields)
        entry, _ = benchmark_checkpoint(record, maps, cfg, torch.device("cpu"))
        rows.append((label, entry["mean"]))
        print(f"{Path(suite).name} · {source} · {label}: {row_cells(entry['mean'])}", flush=True)
    return rows


def row_cells(mean: dict[str, Any], spread: str = "") -> str:
    return (f"{100 * mean['success_rate']:.1f} | {mean['maps_at_97_5']} / {mean['maps']} | "
            f"{fmt(mean['path_ratio_lower_bound'])} | {fmt(mean['path_ratio_planner'])}{spread} | {fmt(mean['spl'])} | "
            f"{100 * mean.get('shield_rate', 0.0):.1f} %")


def run_map(run: Path) -> Path:
    """The paper map a per-map training run trained on, as a one-map suite folder's file."""
    name = Path(load_policy(run).config.env.map).stem
    path = SUITES_DIR / "paper" / f"{name}.yaml"
    if not path.is_file():
        raise SystemExit(f"--runs {run}: trained on {name!r}, not a map of the paper suite")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suites", nargs="*", default=["heldout", "paper"],
                        help="suites of uav_rl/benchmarks or folders of map files")
    parser.add_argument("--checkpoints", nargs="*", default=["generalist_shielded"],
                        help="shipped names, checkpoint files or run dirs")
    parser.add_argument("--slacks", nargs="+", type=float, default=[3.0, 0.0], help="refine_slack values, m")
    parser.add_argument("--runs", nargs="*", default=[], help="run dirs (globs) of per-map policies of the paper maps")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--planner-episodes", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--section", default="refine")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)  # (each flying process sets its own too)
    settings = modes(args.slacks)
    runs = sorted(Path(p) for pattern in args.runs for p in glob.glob(pattern) if Path(p).is_dir())
    if args.runs and not runs:
        raise SystemExit(f"--runs {args.runs}: no run dirs match")
    with tempfile.TemporaryDirectory() as scratch:
        run_suites = {}  # one-map suites, so that a per-map policy flies its own map only
        for run in runs:
            path = run_map(run)
            folder = Path(scratch) / path.stem
            folder.mkdir(exist_ok=True)
            (folder / path.name).write_text(path.read_text())
            run_suites[run] = str(folder)
        jobs = [(c, s) for s in args.suites for c in args.checkpoints] + [(str(r), run_suites[r]) for r in runs]
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            futures = {job: pool.submit(fly, *job, settings, args.episodes, args.planner_episodes) for job in jobs}
            results = {job: future.result() for job, future in futures.items()}

    lines = [f"### Inside the shield or the refiner: {args.episodes} episodes per map, path / hybrid A* over the "
             f"first {args.planner_episodes} successful episodes of each map", "",
             HEADER.format(what="suite", spread=""), "|---|---|---|---|---|---|---|---|---|"]
    for suite in args.suites:
        for checkpoint in args.checkpoints:
            for label, mean in results[(checkpoint, suite)]:
                lines.append(f"| {Path(suite).name} | {display_name(checkpoint)} | {label} | {row_cells(mean)} |")
    if runs:
        lines += ["", f"### Per-map policies ({len(runs)} runs: {', '.join(sorted({r.parent.name for r in runs}))}), "
                  "each flown on its own paper map: means over the runs", "",
                  HEADER.format(what="map", spread=" (min-max over runs)"), "|---|---|---|---|---|---|---|---|---|"]
        by_map: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
        for run in runs:
            for label, mean in results[(str(run), run_suites[run])]:
                by_map[(Path(run_suites[run]).name, label)].append(mean)
        order = [label for label, _ in settings]
        for (name, label), means in sorted(by_map.items(), key=lambda item: (item[0][0], order.index(item[0][1]))):
            average = {key: _mean([m[key] for m in means]) for key in ("success_rate", "path_ratio_lower_bound",
                                                                      "path_ratio_planner", "spl", "shield_rate")}
            ratios = [m["path_ratio_planner"] for m in means if m["path_ratio_planner"] is not None]
            spread = f" ({min(ratios):.3f}-{max(ratios):.3f})" if ratios else ""
            average.update(maps_at_97_5=sum(m["maps_at_97_5"] for m in means), maps=sum(m["maps"] for m in means))
            lines.append(f"| {name} | {len(means)} runs | {label} | {row_cells(average, spread)} |")
    lines += ["", "Flown with `uav_rl.benchmark`'s flights (`shield=true`, or `refine=true refine_slack=S`); "
              "decisions changed: the share of decisions whose yaw rate the shield or the refiner replaced."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


def _mean(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return sum(present) / len(present) if present else None


if __name__ == "__main__":
    main()
