"""Seeds of the wind generalist (issue #35): ``experiment=generalist_wind`` trained, then flown in wind and in still air.

    python -m bench.study.wind_seeds [--seeds 0 1 2 3 4] [--out multirun/study/wind] [--episodes 100] [--jobs 2]
        [--stages train bench] [--section robustness-wind-seeds] [--no-write]

Stage ``train``: one ``python -m uav_rl.train experiment=generalist_wind seed=N`` per seed into ``--out``/seedN (a
finished run, one with ``summary.json``, is skipped). Seed 0 is the shipped ``generalist_wind`` (its
``checkpoints/last.pt``). Stage ``bench``: each seed's ``checkpoints/last.pt`` benchmarked (``python -m
uav_rl.benchmark``, no hybrid A*) under each of :data:`CONDITIONS`: the held-out suite in a 5 m/s wind with 2 m/s
gusts (every episode at 5 m/s: a wind given alone drops the training's range) inside the shield predicting in the
measured drift with a 2 m margin, the same suite in still air, and the moving suite in that wind. Rows per seed, then
the mean over seeds with its 95 % stratified-bootstrap interval (rliable; a seed's score is its mean over the suite's
maps). Writes section ``--section`` on docs/studies/robustness.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from bench.common import ROOT, STUDIES, fmt, publish
from bench.study.sensed_seeds import interval, train

PAGE = STUDIES / "robustness.md"
RECIPE = ["experiment=generalist_wind"]
WIND = ["env.disturbance.wind=5", "env.disturbance.gust=2", "shield_drift=true", "shield_margin=2"]
CONDITIONS: dict[str, tuple[str, str, list[str]]] = {
    "heldout_wind": ("heldout", "wind 5 m/s, gusts 2 m/s; drift, margin 2 m", WIND),
    "heldout_calm": ("heldout", "still air", ["env.disturbance.wind=0", "env.disturbance.gust=0"]),
    "moving_wind": ("moving", "wind 5 m/s, gusts 2 m/s; drift, margin 2 m", WIND),
}
"""name -> (suite, label, the benchmark's overrides)."""


def benchmark(run: Path, condition: str, episodes: int, out: Path) -> dict[str, Any]:
    """``run``'s last.pt benchmarked under ``condition``: its benchmark.json's mean (kept: a finished one is read)."""
    suite, _, overrides = CONDITIONS[condition]
    run_dir = out / condition
    report = run_dir / "benchmark.json"
    if not report.is_file():
        command = [sys.executable, "-m", "uav_rl.benchmark", f"checkpoint={run / 'checkpoints' / 'last.pt'}",
                   f"suite={suite}", f"episodes={episodes}", "planner_episodes=0", *overrides,
                   f"hydra.run.dir={run_dir}"]
        subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        print(f"{run.name} · {condition}: done", flush=True)
    mean: dict[str, Any] = json.loads(report.read_text())["checkpoints"][0]["mean"]
    return mean


def cells(mean: dict[str, Any]) -> str:
    return (f"{fmt(mean['success_rate'], '.1f', 100)} ({mean['maps_at_97_5']}/{mean['maps']}) · "
            f"{fmt(mean.get('path_ratio_lower_bound'), '.3f')}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--out", type=Path, default=ROOT / "multirun" / "study" / "wind")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--stages", nargs="+", choices=["train", "bench"], default=["train", "bench"])
    parser.add_argument("--section", default="robustness-wind-seeds")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    runs = {f"seed{seed}": [*RECIPE, f"seed={seed}"] for seed in args.seeds}
    if "train" in args.stages:
        with ThreadPoolExecutor(args.jobs) as pool:
            for future in [pool.submit(train, name, overrides, args.out) for name, overrides in runs.items()]:
                future.result()
    if "bench" not in args.stages:
        return
    missing = [name for name in runs if not (args.out / name / "summary.json").is_file()]
    if missing:
        raise SystemExit(f"--stages bench: no finished training in {args.out} for {', '.join(missing)}; "
                         "run --stages train")
    jobs = [(name, condition) for name in runs for condition in CONDITIONS]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(benchmark, args.out / name, condition, args.episodes, args.out / "bench" / name)
                   for name, condition in jobs]
        means = {job: future.result() for job, future in zip(jobs, futures, strict=True)}

    heads = [f"{CONDITIONS[c][0]}, {CONDITIONS[c][1]}: success % (maps ≥ 97.5 %) · path / bound" for c in CONDITIONS]
    lines = ["### Seeds of `experiment=generalist_wind`, each `checkpoints/last.pt`", "",
             "| policy | " + " | ".join(heads) + " |", "|---|" + "---|" * len(CONDITIONS)]
    for name in runs:
        label = f"seed {name[4:]}" + (" (shipped)" if name == "seed0" else "")
        lines.append(f"| {label} | " + " | ".join(cells(means[(name, c)]) for c in CONDITIONS) + " |")
    summary = []
    for condition in CONDITIONS:
        scores = [means[(name, condition)] for name in runs]
        summary.append(f"{interval([m['success_rate'] for m in scores], '.1f', 100)} "
                       f"({sum(m['maps_at_97_5'] for m in scores)}/{sum(m['maps'] for m in scores)}) · "
                       + interval([m['path_ratio_lower_bound'] for m in scores], ".3f"))
    lines.append(f"| **{len(runs)} seeds, mean [95 % CI]** | " + " | ".join(summary) + " |")
    trained = {name: json.loads((args.out / name / "summary.json").read_text()) for name in runs}
    lines += ["", "| run | training s | frames | training-evaluation success % (in its training wind) |",
              "|---|---|---|---|"]
    for name, done in trained.items():
        lines.append(f"| {name} | {done['wall_time_s']:.0f} | {done['frames']} | "
                     f"{fmt(done['success_rate'], '.1f', 100)} |")
    lines += ["", f"{args.episodes} episodes per map from the benchmark's seeded headings (seed 0); path / bound: the "
              "flown length over the visibility-graph lower bound of the map, means over the maps. Overrides of each "
              "column: " + "; ".join(f"{c}: `{' '.join(o)}`" for c, (_, _, o) in CONDITIONS.items()) + ". Seeds: "
              "`python -m uav_rl.train experiment=generalist_wind seed=N`, two at a time on the 2-core machine."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
