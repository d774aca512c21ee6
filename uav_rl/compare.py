"""``python -m uav_rl.compare DIR [DIR ...] [--plot FILE] [--profile FILE]``: runs -> tables with 95 % CIs.

A DIR is a run dir (holding ``summary.json``) or any folder above run dirs (a multirun sweep). Runs are
grouped by their Hydra overrides other than ``seed`` (and bookkeeping keys such as ``logger``); each group
gives one row: seeds, success rate mean and IQM, path length and average reward, each with a 95 %
stratified-bootstrap CI, and the median of frames_to_target. Where the runs hold groups of both algorithms of
``--improvement X Y`` (default ``fdppo ppo``) on one map, the probability of improvement P(X > Y) of that map
follows the table. Jobs of a sweep that did not finish are listed after it: those that failed (their
``failed.json``: exit code and error) and those with neither file (still running, or killed).

What it reads must have the shape ``uav_rl.train`` writes: a file that does not (another program's JSON, a
truncated file), a bad option, or a figure or JSON it cannot write ends the command with one ``error:`` line naming
the file or option, exit 2.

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
import typing
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rliable import metrics

from uav_rl import plotting, statistics
from uav_rl.cli import EXIT_CTRL_C, unexpected_line
from uav_rl.plotting import PROFILE_MIN_SIZE_PX, PROFILE_SIZE_PX, BandedCurve
from uav_rl.run_dirs import (
    Run,
    RunDirError,
    UnfinishedRun,
    find_runs,
    find_unfinished,
    unfinished_table,
)
from uav_rl.statistics import BOOTSTRAP_REPS, BOOTSTRAP_SEED, CONFIDENCE, PROFILE_THRESHOLDS, score_matrix

"""Override keys that do not split runs into groups: the seed, Hydra's own and the bookkeeping fields."""
DEFAULT_IMPROVEMENT = ("fdppo", "ppo")
"""The algorithms X, Y of the default ``P(X > Y)`` per map."""
CI_LABEL = f"{100 * CONFIDENCE:g} % stratified-bootstrap CI"
"""How the figures name their bands."""


MAX_REPS = 100_000
"""The most bootstrap resamples ``--reps`` may ask for (each interval holds ``reps`` resampled score matrices)."""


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


def _reps(text: str) -> int:
    try:
        reps = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer in [1, {MAX_REPS}] expected") from None
    if not 1 <= reps <= MAX_REPS:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer in [1, {MAX_REPS}] expected")
    return reps


def _seed(text: str) -> int:
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: an integer in [0, 2**32 - 1] expected") from None
    if not 0 <= seed < 2**32:  # numpy's legacy seeding, which rliable's bootstrap draws from
        raise argparse.ArgumentTypeError(f"{text!r}: an integer in [0, 2**32 - 1] expected")
    return seed


class _OneLineParser(argparse.ArgumentParser):
    """argparse, with a usage error as one ``error:`` line (``--help`` still prints the usage)."""

    def error(self, message: str) -> typing.NoReturn:
        print(f"error: {message} (python -m uav_rl.compare --help)", file=sys.stderr)
        sys.exit(2)


def _check_output(option: str, path: Path | None) -> None:
    """An output the command will write: refused now (before the bootstrap) if its folder is missing or it is a dir."""
    if path is None:
        return
    if path.is_dir():
        raise RunDirError(f"{option} {path}: is a directory; give a file name")
    if not path.parent.is_dir():
        missing = "is not a directory" if path.parent.exists() else "does not exist"
        raise RunDirError(f"{option} {path}: its folder {path.parent} {missing}")


def _written(option: str, path: Path, write: Callable[[], None]) -> None:
    """Run ``write`` (which writes ``path``), turning a failure to write into :class:`RunDirError`."""
    try:
        write()
    except OSError as error:
        raise RunDirError(f"{option} {path}: cannot be written ({error.strerror or type(error).__name__})") from None
    except ValueError as error:  # matplotlib: a file name whose extension is not an image format it writes
        detail = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise RunDirError(f"{option} {path}: cannot be written ({detail})") from None


def main(argv: list[str] | None = None) -> int:
    parser = _OneLineParser(prog="python -m uav_rl.compare", description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="run dirs or multirun dirs")
    parser.add_argument("--plot", type=Path, help="write the learning-curve figure here (PNG)")
    parser.add_argument("--profile", type=Path, help="write the performance profiles of success rate here (PNG)")
    parser.add_argument("--profile-size", type=_size, default=PROFILE_SIZE_PX, metavar="WIDTHxHEIGHT",
                        help=f"size of the --profile PNG in pixels (default {PROFILE_SIZE_PX[0]}x{PROFILE_SIZE_PX[1]})")
    parser.add_argument("--improvement", nargs=2, default=DEFAULT_IMPROVEMENT, metavar=("X", "Y"),
                        help="print P(X > Y) per map for these algorithms (default: fdppo ppo)")
    parser.add_argument("--reps", type=_reps, default=BOOTSTRAP_REPS,
                        help=f"bootstrap resamples per interval (1 to {MAX_REPS})")
    parser.add_argument("--seed", type=_seed, default=BOOTSTRAP_SEED, help="seed of the bootstrap (0 to 2**32 - 1)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args(argv)
    try:
        for option in ("plot", "profile", "json"):
            _check_output(f"--{option}", getattr(args, option))
        runs = find_runs(args.dirs)
        unfinished = find_unfinished(args.dirs)
        return _report(args, runs, unfinished)
    except (FileNotFoundError, RunDirError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted (Ctrl-C)", file=sys.stderr)
        return EXIT_CTRL_C
    except Exception as error:  # a bug: one line, the traceback in the file it names
        print(f"error: {unexpected_line(error, None)}", file=sys.stderr)
        return 1


def _report(args: argparse.Namespace, runs: list[Run], unfinished: list[UnfinishedRun]) -> int:
    """The tables (and the figures and JSON asked for) of ``runs``; the exit code."""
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
        _written("--json", args.json, lambda: args.json.write_text(json.dumps(rows, indent=2)))
    if args.plot:
        _written("--plot", args.plot, lambda: write_curves(runs, args.plot, **bootstrap))
        print(f"wrote {args.plot}")
    if args.profile:
        _written("--profile", args.profile,
                 lambda: write_profile(runs, args.profile, size_px=args.profile_size, **bootstrap))
        print(f"wrote {args.profile}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
