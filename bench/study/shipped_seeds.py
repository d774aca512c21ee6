"""Seeds of a shipped recipe (issue #35): trained, then benchmarked under the conditions it was made for.

    python -m bench.study.shipped_seeds --recipe wind|patrols [--seeds 0 1 2 3 4] [--out multirun/study/RECIPE]
        [--episodes 100] [--jobs 2] [--stages train bench] [--section NAME] [--no-write]

Stage ``train``: one ``python -m uav_rl.train experiment=generalist_RECIPE seed=N`` per seed into ``--out``/seedN (a
finished run, one with ``summary.json``, is skipped). Seed 0 is the shipped ``generalist_RECIPE`` (its run's
checkpoint named in :data:`RECIPES`). Stage ``bench``: each seed's checkpoint benchmarked (``python -m
uav_rl.benchmark``, no hybrid A*; a benchmark.json already in ``--out`` is read, not flown again) under each of the
recipe's conditions:

- ``wind``: the held-out suite in a 5 m/s wind with 2 m/s gusts (every episode at 5 m/s: a wind given alone drops the
  training's range) inside the shield predicting in the measured drift with a 2 m margin, the same suite in still
  air, and the moving suite in that wind;
- ``patrols``: both suites with the policy alone (``shield=false``, as it was trained) and inside the shield.

Rows per seed, then the mean over seeds with its 95 % stratified-bootstrap interval (rliable; a seed's score is its
mean over the suite's maps). Writes section ``--section`` (default ``robustness-RECIPE-seeds``) on
docs/studies/robustness.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, NamedTuple

from bench.common import ROOT, STUDIES, fmt, publish
from bench.study.sensed_seeds import interval, train

PAGE = STUDIES / "robustness.md"
WIND = ["env.disturbance.wind=5", "env.disturbance.gust=2", "shield_drift=true", "shield_margin=2"]


class Recipe(NamedTuple):
    checkpoint: str
    """The file of each run that is flown: the one the shipped policy was taken from."""
    conditions: dict[str, tuple[str, str, list[str]]]
    """name -> (suite, label, the benchmark's overrides)."""


RECIPES = {
    "wind": Recipe("last.pt", {
        "heldout_wind": ("heldout", "wind 5 m/s, gusts 2 m/s; drift, margin 2 m", WIND),
        "heldout_calm": ("heldout", "still air", ["env.disturbance.wind=0", "env.disturbance.gust=0"]),
        "moving_wind": ("moving", "wind 5 m/s, gusts 2 m/s; drift, margin 2 m", WIND),
    }),
    "patrols": Recipe("best.pt", {
        "heldout_alone": ("heldout", "alone", ["shield=false"]),
        "moving_alone": ("moving", "alone", ["shield=false"]),
        "heldout_shield": ("heldout", "inside the shield", ["shield=true"]),
        "moving_shield": ("moving", "inside the shield", ["shield=true"]),
    }),
}


def benchmark(recipe: Recipe, run: Path, condition: str, episodes: int, out: Path) -> dict[str, Any]:
    """``run``'s checkpoint benchmarked under ``condition``: its benchmark.json's mean (a finished one is read)."""
    suite, _, overrides = recipe.conditions[condition]
    run_dir = out / condition
    report = run_dir / "benchmark.json"
    if not report.is_file():
        command = [sys.executable, "-m", "uav_rl.benchmark", f"checkpoint={run / 'checkpoints' / recipe.checkpoint}",
                   f"suite={suite}", f"episodes={episodes}", "planner_episodes=0", *overrides,
                   f"hydra.run.dir={run_dir}"]
        subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        print(f"{run.name} · {condition}: done", flush=True)
    mean: dict[str, Any] = json.loads(report.read_text())["checkpoints"][0]["mean"]
    return mean


def cells(mean: dict[str, Any]) -> str:
    """success % (maps ≥ 97.5 %) · path / bound, and the shielded share when the shield flew."""
    shielded = mean.get("shield_rate")
    return (f"{fmt(mean['success_rate'], '.1f', 100)} ({mean['maps_at_97_5']}/{mean['maps']}) · "
            f"{fmt(mean.get('path_ratio_lower_bound'), '.3f')}"
            + ("" if shielded is None else f" · {fmt(shielded, '.1f', 100)}"))


def summary_cell(means: list[dict[str, Any]]) -> str:
    """The mean over seeds [95 % CI] of success and path / bound, and the maps at ≥ 97.5 % summed."""
    return (f"{interval([m['success_rate'] for m in means], '.1f', 100)} "
            f"({sum(m['maps_at_97_5'] for m in means)}/{sum(m['maps'] for m in means)}) · "
            + interval([m["path_ratio_lower_bound"] for m in means], ".3f"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recipe", required=True, choices=list(RECIPES))
    parser.add_argument("--seeds", nargs="*", type=int, default=[0, 1, 2, 3, 4])
    parser.add_argument("--out", type=Path, default=None, help="default: multirun/study/RECIPE")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--stages", nargs="+", choices=["train", "bench"], default=["train", "bench"])
    parser.add_argument("--section", default=None, help="default: robustness-RECIPE-seeds")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    recipe, experiment = RECIPES[args.recipe], f"generalist_{args.recipe}"
    out: Path = args.out or ROOT / "multirun" / "study" / args.recipe
    runs = {f"seed{seed}": [f"experiment={experiment}", f"seed={seed}"] for seed in args.seeds}
    if "train" in args.stages:
        with ThreadPoolExecutor(args.jobs) as pool:
            for future in [pool.submit(train, name, overrides, out) for name, overrides in runs.items()]:
                future.result()
    if "bench" not in args.stages:
        return
    missing = [name for name in runs if not (out / name / "summary.json").is_file()]
    if missing:
        raise SystemExit(f"--stages bench: no finished training in {out} for {', '.join(missing)}; "
                         "run --stages train")
    conditions = recipe.conditions
    jobs = [(name, condition) for name in runs for condition in conditions]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(benchmark, recipe, out / name, condition, args.episodes, out / "bench" / name)
                   for name, condition in jobs]
        means = {job: future.result() for job, future in zip(jobs, futures, strict=True)}

    heads = [f"{suite}, {label}: success % (maps ≥ 97.5 %) · path / bound"
             + (" · shielded %" if "shield=false" not in overrides else "")
             for suite, label, overrides in conditions.values()]
    lines = [f"### Seeds of `experiment={experiment}`, each `checkpoints/{recipe.checkpoint}`", "",
             "| policy | " + " | ".join(heads) + " |", "|---|" + "---|" * len(conditions)]
    for name in runs:
        label = f"seed {name[4:]}" + (" (shipped)" if name == "seed0" else "")
        lines.append(f"| {label} | " + " | ".join(cells(means[(name, c)]) for c in conditions) + " |")
    lines.append(f"| **{len(runs)} seeds, mean [95 % CI]** | "
                 + " | ".join(summary_cell([means[(name, c)] for name in runs]) for c in conditions) + " |")
    trained = {name: json.loads((out / name / "summary.json").read_text()) for name in runs}
    lines += ["", "| run | training s | frames | training-evaluation success % |", "|---|---|---|---|"]
    for name, done in trained.items():
        lines.append(f"| {name} | {done['wall_time_s']:.0f} | {done['frames']} | "
                     f"{fmt(done['success_rate'], '.1f', 100)} |")
    lines += ["", f"{args.episodes} episodes per map from the benchmark's seeded headings (seed 0); path / bound: the "
              "flown length over the visibility-graph lower bound of the map, means over the maps; shielded: the "
              "share of decisions the shield changed. Overrides of each column: "
              + "; ".join(f"{c}: `{' '.join(o)}`" for c, (_, _, o) in conditions.items()) + ". Seeds: "
              f"`python -m uav_rl.train experiment={experiment} seed=N`, two at a time on the 2-core machine."]
    publish(args.section or f"robustness-{args.recipe}-seeds", lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
