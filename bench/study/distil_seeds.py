"""The refiner distilled into the policy (``python -m uav_rl.distil``): seeds of a distillation, benchmarked.

    python -m bench.study.distil_seeds [--checkpoint generalist_shielded] [--seeds 0 1 2 3 4]
        [--set epochs=16 iterations=10] [--out multirun/study/distil] [--suites heldout paper] [--episodes 100]
        [--planner-episodes 4] [--jobs 2] [--stages distil bench] [--section distil] [--no-write]

Stage ``distil``: one ``python -m uav_rl.distil checkpoint=C seed=N <--set ...>`` per seed into ``--out``/seedN
(a finished seed, one with ``distil.json``, is skipped; an unfinished one runs again from the start). Stage
``bench``: every map of each suite (``uav_rl.benchmark``'s flights) flown by the starting policy as it was trained (inside the shield if it was
trained in one) and inside the refiner (``refine=true``, slack 3 m), and by each seed's ``best.pt`` as it was
trained: one forward pass per decision, no refiner. Rows per seed, and per suite the mean over seeds with a 95 %
stratified-bootstrap interval (rliable). Writes section ``--section`` on the docs page that holds it (a new one
on docs/studies/planner.md); the policies are named by their last path part, never by a machine's path.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bench.common import ROOT, STUDIES, display_name, fmt, publish
from bench.study.refine_suite import fly, row_cells
from uav_rl.statistics import interval_estimates, score_matrix

PAGE = STUDIES / "planner.md"
"""Where this module's section goes when no docs page holds it yet."""

HEADER = ("| suite | policy | flown | success % | maps ≥ 97.5 % | path / bound | path / hybrid A* | SPL | "
          "decisions changed |")
AS_TRAINED: dict[str, Any] = {}  # benchmark's default: each policy flown as it was trained
REFINED = {"refine": True, "refine_slack": 3.0}


def distil(checkpoint: str, seed: int, sets: list[str], out: Path) -> dict[str, Any]:
    """One seed's distillation (skipped when it finished: its distil.json exists); its distil.json."""
    run = out / f"seed{seed}"
    if not (run / "distil.json").is_file():
        command = [sys.executable, "-m", "uav_rl.distil", f"checkpoint={checkpoint}", f"seed={seed}",
                   "progress=false", *sets, f"hydra.run.dir={run}"]
        print(" ".join(command), flush=True)
        subprocess.run(command, check=True, cwd=ROOT)
    return json.loads((run / "distil.json").read_text())


def mean_interval(values: list[float]) -> str:
    """Mean over seeds and its 95 % bootstrap interval."""
    if len(values) < 2:
        return fmt(values[0]) if values else "–"
    ((point, (low, high)),) = interval_estimates(score_matrix(values), {"mean": np.mean}).values()
    return f"{point:.3f} [{low:.3f}, {high:.3f}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", default="generalist_shielded", help="the policy distilled (name, file, run dir)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--set", nargs="*", default=[], help="uav_rl.distil overrides, e.g. epochs=16")
    parser.add_argument("--out", type=Path, default=ROOT / "multirun" / "study" / "distil")
    parser.add_argument("--suites", nargs="*", default=["heldout", "paper"],
                        help="suites of uav_rl/benchmarks or folders of map files")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--planner-episodes", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--stages", nargs="+", choices=["distil", "bench"], default=["distil", "bench"])
    parser.add_argument("--section", default="distil")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    runs = {seed: args.out / f"seed{seed}" for seed in args.seeds}
    if "distil" in args.stages:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            for future in [pool.submit(distil, args.checkpoint, seed, args.set, args.out) for seed in args.seeds]:
                future.result()
    if "bench" not in args.stages:
        return
    missing = [str(run) for run in runs.values() if not (run / "distil.json").is_file()]
    if missing:
        raise SystemExit(f"--stages bench: no finished distillation in {', '.join(missing)}; run --stages distil")
    summaries = {seed: json.loads((run / "distil.json").read_text()) for seed, run in runs.items()}
    jobs = [(args.checkpoint, suite, [("as trained", AS_TRAINED), ("refine, slack 3 m", REFINED)])
            for suite in args.suites]
    jobs += [(str(run), suite, [("as trained", AS_TRAINED)]) for run in runs.values() for suite in args.suites]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = [pool.submit(fly, source, suite, settings, args.episodes, args.planner_episodes)
                   for source, suite, settings in jobs]
        results = {(source, suite): future.result() for (source, suite, _), future in zip(jobs, futures, strict=True)}

    sets = " ".join(args.set) or "the defaults"
    start_name = display_name(args.checkpoint)
    lines = [f"### {start_name} distilled from the refiner ({sets}; seeds {', '.join(map(str, args.seeds))}), "
             f"flown without it: {args.episodes} episodes per map, path / hybrid A* over the first "
             f"{args.planner_episodes} successful episodes of each map", "", HEADER, "|---|---|---|---|---|---|---|---|---|"]
    for suite in args.suites:
        name = Path(suite).name
        for label, mean in results[(args.checkpoint, suite)]:
            lines.append(f"| {name} | {start_name} (the start) | {label} | {row_cells(mean)} |")
        means = {seed: results[(str(run), suite)][0][1] for seed, run in runs.items()}
        for seed, mean in means.items():
            lines.append(f"| {name} | distilled, seed {seed} | as trained | {row_cells(mean)} |")
        cells = {key: mean_interval([m[key] for m in means.values() if m[key] is not None])
                 for key in ("path_ratio_lower_bound", "path_ratio_planner", "spl")}
        success = [100 * m["success_rate"] for m in means.values()]
        lines.append(f"| {name} | **distilled, mean [95 % CI]** | as trained | {np.mean(success):.1f} (min "
                     f"{min(success):.1f}) | {sum(m['maps_at_97_5'] for m in means.values())} / "
                     f"{sum(m['maps'] for m in means.values())} | {cells['path_ratio_lower_bound']} | "
                     f"{cells['path_ratio_planner']} | {cells['spl']} | – |")
    lines += ["", "| seed | distillation s | labels | best iteration | evaluation: start → best path m (refiner over "
              "the start) |", "|---|---|---|---|---|"]
    for seed, summary in summaries.items():
        start, best, teacher = summary["iterations"][0], summary["best"], summary["teacher"]
        lines.append(f"| {seed} | {summary['wall_time_s']:.0f} | {summary['iterations'][-1]['labels']} | "
                     f"{best['iteration']} | {fmt(start['path_length'], '.1f')} → {fmt(best['path_length'], '.1f')} "
                     f"({fmt(teacher['path_length'], '.1f')}) |")
    lines += ["", "As trained: the policy as its config says (inside the lookahead shield when it was trained in one); "
              "decisions changed: the share whose yaw rate the shield or the refiner replaced. Evaluation: "
              "`uav_rl.distil`'s own (`eval_episodes` episodes on the checkpoint's training map: random maps for a "
              "generalist, random headings for a per-map policy); best: the best of the iterations' evaluations on "
              "those same episodes."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
