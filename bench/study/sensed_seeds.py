"""Seeds of the sensed-map planner and the reactive baseline (issue #33): trained, then flown on sensed maps.

    python -m bench.study.sensed_seeds [--seeds 1 2 3 4] [--out multirun/study/sensed] [--suite heldout]
        [--episodes 100] [--planner-episodes 4] [--jobs 2] [--stages train bench] [--section sensed_seeds]
        [--no-write]

Stage ``train``: one ``python -m uav_rl.train experiment=generalist_sensed seed=N`` per seed into ``--out``/seedN and
the reactive sensor-only baseline (``REACTIVE``: the 16-ray sensor, no map in its observation, the generalist
study's best reactive recipe) into ``--out``/reactive; a finished run (one with ``summary.json``) is skipped, an
unfinished one starts again. Seed 0 is the shipped ``generalist_sensed`` (trained by the same command). Stage
``bench``: each policy on ``--suite`` with nothing known (``sensed.yaml``'s ``prior_0``), and the reactive baseline
with the whole map as well (it reads no map, so both must agree). Rows per seed, then the mean over seeds with a
95 % stratified-bootstrap interval (rliable; the score of a seed is its mean over the suite's maps). Writes section
``--section`` on docs/studies/sensed-maps.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from bench.common import ROOT, STUDIES, fmt, publish
from bench.study.sensed import benchmark
from uav_rl.statistics import interval_estimates, score_matrix

PAGE = STUDIES / "sensed-maps.md"
SHIPPED = "generalist_sensed"
"""Seed 0: the shipped policy, made by ``experiment=generalist_sensed seed=0``."""
RECIPE = ["experiment=generalist_sensed"]
REACTIVE = ["env=random", "env.observation=sensor", "env.reward.shaping=geodesic", "seed=0", "total_frames=300000",
            "eval.episodes=100", "eval.interval_frames=32768", "collector=single", "eval.background=false"]
"""The reactive baseline: docs/studies/generalist.md's best sensor-only variant (98.4 % held out, 3 seeds)."""
KEYS = ("path_ratio_lower_bound", "path_ratio_planner", "path_ratio_replanner")


def train(name: str, overrides: list[str], out: Path) -> Path:
    """One training run into ``out/name`` (skipped when its summary.json exists); the run dir."""
    run = out / name
    if not (run / "summary.json").is_file():
        command = [sys.executable, "-m", "uav_rl.train", *overrides, "logger=csv", "progress=false",
                   f"hydra.run.dir={run}"]
        print(" ".join(command), flush=True)
        subprocess.run(command, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    return run


def interval(values: list[float], spec: str, scale: float = 1.0) -> str:
    """Mean over seeds and its 95 % stratified-bootstrap interval."""
    if len(values) < 2:
        return fmt(values[0] if values else None, spec, scale)
    ((point, (low, high)),) = interval_estimates(score_matrix(values), {"mean": np.mean}).values()
    return f"{fmt(point, spec, scale)} [{fmt(low, spec, scale)}, {fmt(high, spec, scale)}]"


def cells(mean: dict[str, Any]) -> str:
    return (f"{fmt(mean['success_rate'], '.1f', 100)} | {mean['maps_at_97_5']}/{mean['maps']} | "
            + " | ".join(fmt(mean.get(key), ".3f") for key in KEYS)
            + f" | {fmt(mean.get('replanner_success_rate'), '.1f', 100)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="*", type=int, default=[1, 2, 3, 4], help="seeds trained (0 is shipped)")
    parser.add_argument("--out", type=Path, default=ROOT / "multirun" / "study" / "sensed")
    parser.add_argument("--suite", default="heldout")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--planner-episodes", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--stages", nargs="+", choices=["train", "bench"], default=["train", "bench"])
    parser.add_argument("--section", default="sensed_seeds")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    runs = {f"seed{seed}": [*RECIPE, f"seed={seed}"] for seed in args.seeds} | {"reactive": REACTIVE}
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
    policies = {"seed0": SHIPPED} | {name: str(args.out / name) for name in runs}
    jobs = [(name, "prior_0") for name in policies] + [("reactive", "full")]
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(benchmark, args.suite, condition, [policies[name]], args.episodes,
                               args.planner_episodes, args.out / "bench" / name) for name, condition in jobs]
        means = {job: future.result()["checkpoints"][0]["mean"] for job, future in zip(jobs, futures, strict=True)}

    seeds = [name for name in policies if name.startswith("seed")]
    trained = {name: json.loads((args.out / name / "summary.json").read_text()) for name in runs}
    lines = [f"### Seeds of `experiment=generalist_sensed` and the reactive baseline, {Path(args.suite).name}, nothing "
             "known", "", "| policy | flown | success % | maps ≥ 97.5 % | path / bound | path / hybrid A* | "
             "path / replanning A* | replanning A* success % |", "|---|---|---|---|---|---|---|---|"]
    for name in seeds:
        label = f"seed {name[4:]}" + (" (shipped)" if policies[name] == SHIPPED else "")
        lines.append(f"| {label} | sensed, prior 0 | {cells(means[(name, 'prior_0')])} |")
    seed_means = [means[(name, "prior_0")] for name in seeds]
    lines.append(f"| **{len(seeds)} seeds, mean [95 % CI]** | sensed, prior 0 | "
                 f"{interval([m['success_rate'] for m in seed_means], '.1f', 100)} | "
                 f"{sum(m['maps_at_97_5'] for m in seed_means)}/{sum(m['maps'] for m in seed_means)} | "
                 + " | ".join(interval([m[key] for m in seed_means if m.get(key) is not None], ".3f") for key in KEYS)
                 + " | – |")
    for condition, label in (("prior_0", "sensed, prior 0"), ("full", "full map")):
        lines.append(f"| reactive (sensor only) | {label} | {cells(means[('reactive', condition)])} |")
    lines += ["", "| run | training s | frames | training-evaluation success % |", "|---|---|---|---|"]
    for name, summary in trained.items():
        lines.append(f"| {name} | {summary['wall_time_s']:.0f} | {summary['frames']} | "
                     f"{fmt(summary['success_rate'], '.1f', 100)} |")
    lines += ["", f"{args.episodes} episodes per map from the benchmark's seeded headings; hybrid A* and the "
              f"replanning hybrid A* from the headings of each map's first {args.planner_episodes} successful "
              "episodes (so their columns differ a little between policies). Seeds: `python -m uav_rl.train "
              "experiment=generalist_sensed seed=N`; reactive: `python -m uav_rl.train " + " ".join(REACTIVE) + "`. "
              "Training times from runs sharing the 2-core machine two at a time."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
