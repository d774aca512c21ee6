"""``python -m uav_rl.compare DIR [DIR ...] [--plot FILE] [--profile FILE]``: runs -> tables with 95 % CIs.

A DIR is a run dir (holding ``summary.json``) or any folder above run dirs (a multirun sweep). Runs are
grouped by their Hydra overrides other than ``seed`` (and bookkeeping keys such as ``logger``); each group
gives one row: seeds, success rate mean and IQM, path length and average reward, each with a 95 %
stratified-bootstrap CI, and the median of frames_to_target. Where the runs hold groups of both algorithms of
``--improvement X Y`` (default ``fdppo ppo``) on one map, the probability of improvement P(X > Y) of that map
follows the table. Jobs of a sweep that did not finish are listed after it: those that failed (their
``failed.json``: exit code and error) and those with neither file (still running, or killed).

The statistics are rliable's (Agarwal et al., "Deep RL at the edge of the statistical precipice", NeurIPS
2021): the score of a run is its final success rate, the tasks are the maps, and a group (one algorithm on
one map) is a ``[runs, 1]`` score matrix (``uav_rl.statistics`` wraps rliable; ``uav_rl.plotting`` draws the
figures). This module only reads the run dirs, groups them and writes the tables.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rliable import metrics

from uav_rl import plotting, statistics
from uav_rl.cli import FAILED_FILE, override_key
from uav_rl.config import BOOKKEEPING_FIELDS
from uav_rl.plotting import PROFILE_MIN_SIZE_PX, PROFILE_SIZE_PX, BandedCurve
from uav_rl.statistics import BOOTSTRAP_REPS, BOOTSTRAP_SEED, CONFIDENCE, PROFILE_THRESHOLDS, score_matrix

IGNORED_OVERRIDES = ("seed", "hydra", *BOOKKEEPING_FIELDS)
"""Override keys that do not split runs into groups: the seed, Hydra's own and the bookkeeping fields."""
DEFAULT_IMPROVEMENT = ("fdppo", "ppo")
"""The algorithms X, Y of the default ``P(X > Y)`` per map."""
CI_LABEL = f"{100 * CONFIDENCE:g} % stratified-bootstrap CI"
"""How the figures name their bands."""


@dataclass
class Run:
    """One run dir: its ``summary.json``, Hydra overrides and evaluation history."""

    path: Path
    summary: dict[str, Any]
    overrides: list[str]
    evaluations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def group(self) -> str:
        """``ALGO on MAP``, plus the overrides other than :data:`IGNORED_OVERRIDES` that tell the runs apart."""
        kept = [o for o in self.overrides
                if override_key(o).split(".")[0] not in IGNORED_OVERRIDES and not override_key(o).startswith("hydra")]
        base = f"{self.summary.get('algo')} on {self.summary.get('env')}"
        # `algo=ppo` is already in the name; `algo=ppo_paper` (same algo.name, other preset) is not.
        named = {f"algo={self.summary.get('algo')}", f"env={self.summary.get('env')}"}
        extra = [o for o in kept if o not in named]
        return base + (f" ({', '.join(sorted(extra))})" if extra else "")


def find_runs(paths: list[Path]) -> list[Run]:
    """Every run dir under ``paths`` (a dir with summary.json), sorted by path."""
    runs = []
    for root in paths:
        if not root.exists():
            raise FileNotFoundError(f"{root}: no such directory")
        candidates = [root] if (root / "summary.json").is_file() else sorted(p.parent for p in root.rglob("summary.json"))
        for run_dir in candidates:
            overrides_file = run_dir / ".hydra" / "overrides.yaml"
            overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else []
            evaluations_file = run_dir / "evaluations.json"
            if evaluations_file.is_file():
                evaluations = json.loads(evaluations_file.read_text())["evaluations"]
            else:
                evaluations = _evaluations_from_csv(run_dir)
            runs.append(Run(run_dir, json.loads((run_dir / "summary.json").read_text()), overrides or [], evaluations))
    return runs


@dataclass
class UnfinishedRun:
    """A Hydra job dir without ``summary.json``: ``exit_code``/``error`` from its ``failed.json``, else None."""

    path: Path
    overrides: list[str]
    exit_code: int | None
    error: str | None


def find_unfinished(paths: list[Path]) -> list[UnfinishedRun]:
    """Every training job dir under ``paths`` (Hydra's ``.hydra/`` of ``uav_rl.train``) without summary.json."""
    found = []
    for root in paths:
        for overrides_file in sorted(root.rglob(".hydra/overrides.yaml")):
            run_dir = overrides_file.parent.parent
            hydra_file = overrides_file.with_name("hydra.yaml")
            if (run_dir / "summary.json").is_file() or not hydra_file.is_file():
                continue
            if (yaml.safe_load(hydra_file.read_text()) or {}).get("hydra", {}).get("job", {}).get("name") != "train":
                continue  # an evaluate / benchmark / plan run dir
            failed = run_dir / FAILED_FILE
            record = json.loads(failed.read_text()) if failed.is_file() else {}
            found.append(UnfinishedRun(run_dir, yaml.safe_load(overrides_file.read_text()) or [],
                                       record.get("exit_code"), record.get("error")))
    return found


def unfinished_table(unfinished: list[UnfinishedRun], root: Path | None = None) -> str:
    """Markdown: one row per unfinished job (path relative to ``root`` where it lies below it)."""
    failed = sum(u.error is not None for u in unfinished)
    lines = [f"Unfinished jobs: {failed} failed, {len(unfinished) - failed} without a result (still running, "
             "or killed)", "", "| run | overrides | exit code | error |", "|---|---|---|---|"]
    for run in unfinished:
        path = run.path.relative_to(root) if root is not None and run.path.is_relative_to(root) else run.path
        kept = [o for o in run.overrides if not override_key(o).startswith("hydra")]
        code = "–" if run.exit_code is None else str(run.exit_code)
        error = "no summary.json or failed.json" if run.error is None else run.error.replace("|", "\\|")
        lines.append(f"| {path} | {' '.join(kept)} | {code} | {error} |")
    return "\n".join(lines)


def _evaluations_from_csv(run_dir: Path) -> list[dict[str, Any]]:
    """Evaluation history from a csv logger's ``scalars/eval/*.csv`` (runs without evaluations.json)."""
    columns: dict[str, dict[int, float]] = {}
    for key in ("success_rate", "average_reward"):
        for csv in run_dir.glob(f"logs/*/scalars/eval/{key}.csv"):
            rows = (line.split(",") for line in csv.read_text().splitlines() if line.strip())
            columns[key] = {int(float(step)): float(value) for step, value in rows}
    if len(columns) < 2:
        return []
    frames = sorted(set(columns["success_rate"]) & set(columns["average_reward"]))
    return [{"frames": f, "success_rate": columns["success_rate"][f], "average_reward": columns["average_reward"][f]}
            for f in frames]


@dataclass
class Improvement:
    """``P(X > Y)``: the probability that a run of group X scores above a run of group Y (ties count 1/2)."""

    x_group: str
    y_group: str
    map: str
    x_runs: int
    y_runs: int
    probability: float
    ci: tuple[float, float]


def _groups(runs: list[Run]) -> dict[str, list[Run]]:
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        groups[run.group].append(run)
    return dict(sorted(groups.items()))


def _success(members: list[Run]) -> np.ndarray:
    """The ``[runs, 1]`` success-rate matrix of a group (one map), %."""
    return score_matrix([100 * r.summary["success_rate"] for r in members])


def group_probability_of_improvement(
    runs: list[Run], x_group: str, y_group: str, *, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED
) -> Improvement:
    """P(X > Y) of two groups of runs with a stratified-bootstrap CI (their score matrices through
    :func:`uav_rl.statistics.probability_of_improvement`).

    The score of a run is its success rate. rliable averages ``P(X_m > Y_m)`` over the tasks m (maps); a group
    is one algorithm on one map, so that is one task. The two groups' runs are resampled independently.

    Args:
        runs: runs from :func:`find_runs`.
        x_group: a group name (:attr:`Run.group`), the X of ``P(X > Y)``.
        y_group: another group name, the Y.
        reps: bootstrap resamples.
        seed: seed of the resampling.

    Raises:
        KeyError: a group that no run belongs to.
        ValueError: the groups are on different maps.
    """
    groups = _groups(runs)
    for name in (x_group, y_group):
        if name not in groups:
            raise KeyError(f"no runs in group {name!r}; groups: {', '.join(groups)}")
    x_map, y_map = (str(groups[name][0].summary.get("env")) for name in (x_group, y_group))
    if x_map != y_map:
        raise ValueError(f"{x_group!r} is on {x_map}, {y_group!r} on {y_map}: P(X > Y) compares one map")
    x_scores, y_scores = _success(groups[x_group]), _success(groups[y_group])
    probability, ci = statistics.probability_of_improvement(x_scores, y_scores, reps=reps, seed=seed)
    return Improvement(x_group, y_group, x_map, len(x_scores), len(y_scores), probability, ci)


def improvements(runs: list[Run], x_algo: str, y_algo: str, **bootstrap: int) -> list[Improvement]:
    """``P(x_algo > y_algo)`` for every pair of an ``x_algo`` group and a ``y_algo`` group on the same map."""
    by_map: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    for name, members in _groups(runs).items():
        by_map[str(members[0].summary.get("env"))][str(members[0].summary.get("algo"))].append(name)
    return [group_probability_of_improvement(runs, x, y, **bootstrap)
            for _, algos in sorted(by_map.items()) for x in algos[x_algo] for y in algos[y_algo]]


def improvement_table(items: list[Improvement], x_algo: str, y_algo: str) -> str:
    """The markdown table of :func:`improvements`, one row per pair of groups."""
    lines = [f"P({x_algo} > {y_algo}) per map (success rate per run; stratified-bootstrap 95 % CI over runs):", "",
             "| map | X | Y | runs X / Y | P(X > Y) [95 % CI] |", "|---|---|---|---|---|"]
    lines += [f"| {i.map} | {i.x_group} | {i.y_group} | {i.x_runs} / {i.y_runs} | "
              f"{i.probability:.2f} [{i.ci[0]:.2f}, {i.ci[1]:.2f}] |" for i in items]
    return "\n".join(lines)


def _fmt(value: float | None, digits: int = 1) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def group_rows(runs: list[Run], **bootstrap: int) -> list[dict[str, Any]]:
    """One row per group: success mean and IQM, path length and reward, each with its 95 % stratified-bootstrap CI."""
    rows = []
    for name, members in _groups(runs).items():
        # IQM: the mean of the middle 50 % of runs x tasks (scipy's 25 % trimmed mean).
        success = statistics.interval_estimates(
            _success(members), {"mean": metrics.aggregate_mean, "iqm": metrics.aggregate_iqm}, **bootstrap)
        mean = {"mean": metrics.aggregate_mean}
        paths = [r.summary["path_length"] for r in members if r.summary.get("path_length") is not None]
        path = statistics.interval_estimates(score_matrix(paths), mean, **bootstrap)["mean"] if paths else None
        rewards = score_matrix([r.summary["average_reward"] for r in members])
        reward = statistics.interval_estimates(rewards, mean, **bootstrap)["mean"]
        targets = [r.summary.get("frames_to_target") for r in members]
        reached = [t for t in targets if t is not None]
        rows.append({
            "group": name,
            "seeds": sorted(r.summary.get("seed") for r in members),
            "success_mean": success["mean"][0],
            "success_ci": success["mean"][1],
            "success_iqm": success["iqm"][0],
            "success_iqm_ci": success["iqm"][1],
            "path_length": path[0] if path else None,
            "path_length_ci": path[1] if path else None,
            "average_reward": reward[0],
            "reward_ci": reward[1],
            "frames_to_target_median": float(np.median(reached)) if len(reached) == len(targets) else None,
            "reached_target": f"{len(reached)}/{len(targets)}",
            "wall_time_s_median": float(np.median([r.summary.get("wall_time_s", math.nan) for r in members])),
        })
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    header = ("| group | seeds | success % (mean [95 % stratified-bootstrap CI]) | IQM [95 % CI] | path length m | "
              "average reward | reached 97.5 % | frames_to_target (median) | wall s (median) |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ci, iqm_ci = r["success_ci"], r["success_iqm_ci"]
        path = "–" if r["path_length"] is None else (
            f"{r['path_length']:.1f} [{r['path_length_ci'][0]:.1f}, {r['path_length_ci'][1]:.1f}]")
        lines.append(
            f"| {r['group']} | {len(r['seeds'])} | {r['success_mean']:.1f} [{ci[0]:.1f}, {ci[1]:.1f}] | "
            f"{r['success_iqm']:.1f} [{iqm_ci[0]:.1f}, {iqm_ci[1]:.1f}] | {path} | {r['average_reward']:.2f} "
            f"[{r['reward_ci'][0]:.2f}, {r['reward_ci'][1]:.2f}] | {r['reached_target']} | "
            f"{_fmt(r['frames_to_target_median'], 0)} | {_fmt(r['wall_time_s_median'])} |"
        )
    return "\n".join(lines)


def performance_profiles(
    runs: list[Run], *, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per group, the fraction of runs whose success rate (%) exceeds each τ of :data:`PROFILE_THRESHOLDS`.

    Returns:
        group -> (profile ``[τ]``, its 95 % stratified-bootstrap CI ``[2, τ]``); see
        :func:`uav_rl.statistics.performance_profiles`.
    """
    scores = {name: _success(members) for name, members in _groups(runs).items()}
    return statistics.performance_profiles(scores, reps=reps, seed=seed)


def write_profile(
    runs: list[Run], path: Path, *, size_px: tuple[int, int] = PROFILE_SIZE_PX, **bootstrap: int
) -> None:
    """Draw :func:`performance_profiles` with their bands into the PNG ``path`` of ``size_px`` pixels."""
    sizes = {name: len(members) for name, members in _groups(runs).items()}
    curves = {name: BandedCurve(PROFILE_THRESHOLDS, profile, PROFILE_THRESHOLDS, band, sizes[name])
              for name, (profile, band) in performance_profiles(runs, **bootstrap).items()}
    plotting.plot_performance_profile(curves, path, size_px=size_px, title=f"score distributions, {CI_LABEL}")


def write_curves(runs: list[Run], path: Path, **bootstrap: int) -> None:
    """Evaluation success and average reward against frames: mean and 95 % stratified-bootstrap band per group.

    The band is rliable's interval of the mean over runs at each evaluation frame
    (:func:`uav_rl.statistics.mean_band`); frames where some run has no evaluation yet get the mean line but
    no band. Runs without evaluations are left out.
    """
    success: dict[str, BandedCurve] = {}
    reward: dict[str, BandedCurve] = {}
    for name, members in _groups(runs).items():
        evaluated = [r for r in members if r.evaluations]
        if not evaluated:
            continue
        frames = np.array(sorted({e["frames"] for r in evaluated for e in r.evaluations}))
        for curves, key, scale in ((success, "success_rate", 100.0), (reward, "average_reward", 1.0)):
            # Each run's curve is held constant after its last evaluation (step interpolation).
            table = np.array([[_value_at(r.evaluations, f, key) * scale for f in frames] for r in evaluated])
            complete = ~np.isnan(table).any(axis=0)
            band = statistics.mean_band(table[:, complete], **bootstrap) if complete.any() else np.empty((2, 0))
            curves[name] = BandedCurve(frames, np.nanmean(table, axis=0), frames[complete], band, len(evaluated))
    plotting.plot_curves(success, reward, path, title=f"mean and {CI_LABEL} over seeds")


def _value_at(evaluations: list[dict[str, Any]], frames: int, key: str) -> float:
    before = [e for e in evaluations if e["frames"] <= frames]
    return float(before[-1][key]) if before else math.nan


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, e.g. 900x600") from None
    if width < PROFILE_MIN_SIZE_PX[0] or height < PROFILE_MIN_SIZE_PX[1]:
        raise argparse.ArgumentTypeError(f"{text!r}: at least {PROFILE_MIN_SIZE_PX[0]}x{PROFILE_MIN_SIZE_PX[1]}")
    return width, height


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uav_rl.compare", description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="run dirs or multirun dirs")
    parser.add_argument("--plot", type=Path, help="write the learning-curve figure here (PNG)")
    parser.add_argument("--profile", type=Path, help="write the performance profiles of success rate here (PNG)")
    parser.add_argument("--profile-size", type=_size, default=PROFILE_SIZE_PX, metavar="WIDTHxHEIGHT",
                        help=f"size of the --profile PNG in pixels (default {PROFILE_SIZE_PX[0]}x{PROFILE_SIZE_PX[1]})")
    parser.add_argument("--improvement", nargs=2, default=DEFAULT_IMPROVEMENT, metavar=("X", "Y"),
                        help="print P(X > Y) per map for these algorithms (default: fdppo ppo)")
    parser.add_argument("--reps", type=int, default=BOOTSTRAP_REPS, help="bootstrap resamples per interval")
    parser.add_argument("--seed", type=int, default=BOOTSTRAP_SEED, help="seed of the bootstrap")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args(argv)
    try:
        runs = find_runs(args.dirs)
        unfinished = find_unfinished(args.dirs)
    except (FileNotFoundError, json.JSONDecodeError, yaml.YAMLError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    root = args.dirs[0] if len(args.dirs) == 1 else None
    if not runs:
        if unfinished:
            print(unfinished_table(unfinished, root))
        print(f"error: no summary.json under {', '.join(map(str, args.dirs))}", file=sys.stderr)
        return 2
    bootstrap = {"reps": args.reps, "seed": args.seed}
    rows = group_rows(runs, **bootstrap)
    print(markdown_table(rows))
    pairs = improvements(runs, *args.improvement, **bootstrap)
    if pairs:
        print("\n" + improvement_table(pairs, *args.improvement))
    if unfinished:
        print("\n" + unfinished_table(unfinished, root))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    if args.plot:
        write_curves(runs, args.plot, **bootstrap)
        print(f"wrote {args.plot}")
    if args.profile:
        write_profile(runs, args.profile, size_px=args.profile_size, **bootstrap)
        print(f"wrote {args.profile}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
