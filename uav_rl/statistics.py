"""Aggregate statistics of run scores through rliable: interval estimates, P(X > Y), performance profiles.

rliable is Agarwal et al., "Deep RL at the edge of the statistical precipice" (NeurIPS 2021). Everything here
works on numpy score matrices ``[runs, tasks]`` (or ``[runs, tasks, points]`` for curves) and bootstraps with
stratified resampling of the runs of each task; reading runs and writing tables is ``uav_rl.compare``'s.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager

import numpy as np
from absl import logging as absl_logging
from rliable import library, metrics

# rliable imports absl, whose logging handler keeps the sys.stderr of import time and *closes* it when logging is
# reconfigured (as Hydra does at every run) if sys.stderr has been redirected since (absl's
# PythonHandler.close). Pointing it at the process's own stderr, which absl never closes, keeps a redirected
# stderr (a test's capture, a caller's redirect_stderr) alive.
absl_logging.get_absl_handler().python_handler.setStream(sys.__stderr__)

CONFIDENCE = 0.95
"""Coverage of every interval estimate (rliable's default)."""
BOOTSTRAP_REPS = 2000
"""Bootstrap resamples per interval estimate: rliable's default for performance profiles. Our choice over its
50 000 for intervals: arch resamples in a Python loop (~0.1 ms a resample), and the 54-group ablation table
needs three estimates a group."""
BOOTSTRAP_SEED = 0
"""Seed of numpy's global RNG while rliable bootstraps (see :func:`seeded_global_rng`)."""
PROFILE_THRESHOLDS = np.linspace(0.0, 100.0, 101)
"""Success-rate thresholds τ of the performance profile, % (every percent)."""

ScoreMetric = Callable[[np.ndarray], float]
"""An aggregate metric of a ``[runs, tasks]`` score matrix, e.g. ``rliable.metrics.aggregate_iqm``."""
Interval = tuple[float, tuple[float, float]]
"""A point estimate and its ``(low, high)`` confidence interval."""


@contextmanager
def seeded_global_rng(seed: int) -> Iterator[None]:
    """Seed numpy's global RNG for the block, then restore the caller's state.

    rliable 1.2 draws its stratified-bootstrap indices from ``np.random.choice``
    (``StratifiedBootstrap.update_indices``) and ignores ``random_state`` for them (passing it only raises
    arch's FutureWarning), so seeding the global RNG is what makes its intervals the same run to run.

    Args:
        seed: seed of numpy's global RNG inside the block.
    """
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def score_matrix(values: list[float] | np.ndarray) -> np.ndarray:
    """Scores of one task as rliable's ``[runs, tasks]`` matrix.

    Args:
        values: one score per run.

    Returns:
        The ``[runs, 1]`` float matrix.
    """
    return np.asarray(values, dtype=float).reshape(-1, 1)


def interval_estimates(
    scores: np.ndarray,
    aggregates: Mapping[str, ScoreMetric],
    *,
    reps: int = BOOTSTRAP_REPS,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, Interval]:
    """Point estimates and stratified-bootstrap CIs of aggregate metrics (``rliable.library.get_interval_estimates``).

    Args:
        scores: a ``[runs, tasks]`` score matrix.
        aggregates: name -> metric of a score matrix, e.g. ``rliable.metrics.aggregate_iqm``.
        reps: bootstrap resamples.
        seed: seed of the resampling; the same seed gives the same intervals.

    Returns:
        name -> (point estimate, (low, high)) at :data:`CONFIDENCE`.
    """
    names = list(aggregates)

    def aggregate(matrix: np.ndarray) -> np.ndarray:
        return np.array([aggregates[name](matrix) for name in names])

    with seeded_global_rng(seed):
        points, intervals = library.get_interval_estimates(
            {"scores": scores}, aggregate, reps=reps, confidence_interval_size=CONFIDENCE)
    low, high = intervals["scores"]
    return {name: (float(points["scores"][i]), (float(low[i]), float(high[i]))) for i, name in enumerate(names)}


def probability_of_improvement(
    x_scores: np.ndarray, y_scores: np.ndarray, *, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED
) -> Interval:
    """P(X > Y) with a stratified-bootstrap CI (``rliable.metrics.probability_of_improvement``).

    The probability that a run of X scores above a run of Y, ties counting 1/2, averaged over the tasks m
    (``P(X_m > Y_m)``). The runs of X and of Y are resampled independently.

    Args:
        x_scores: the ``[runs X, tasks]`` score matrix of X.
        y_scores: the ``[runs Y, tasks]`` score matrix of Y, the same tasks.
        reps: bootstrap resamples.
        seed: seed of the resampling.

    Returns:
        (P(X > Y), (low, high)) at :data:`CONFIDENCE`.
    """

    def improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.array([metrics.probability_of_improvement(x, y)])

    with seeded_global_rng(seed):
        points, intervals = library.get_interval_estimates(
            {"p": [x_scores, y_scores]}, improvement, reps=reps, confidence_interval_size=CONFIDENCE)
    return float(points["p"][0]), (float(intervals["p"][0, 0]), float(intervals["p"][1, 0]))


def performance_profiles(
    scores: Mapping[str, np.ndarray],
    *,
    thresholds: np.ndarray = PROFILE_THRESHOLDS,
    reps: int = BOOTSTRAP_REPS,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Score distributions: the fraction of runs scoring above each τ (``rliable.library.create_performance_profile``).

    Args:
        scores: name -> ``[runs, tasks]`` score matrix.
        thresholds: the τ, in the scores' unit.
        reps: bootstrap resamples of the bands.
        seed: seed of the resampling.

    Returns:
        name -> (profile ``[τ]``, its stratified-bootstrap CI ``[2, τ]`` at :data:`CONFIDENCE`).
    """
    with seeded_global_rng(seed):
        profiles, bands = library.create_performance_profile(
            dict(scores), thresholds, reps=reps, confidence_interval_size=CONFIDENCE)
    return {name: (profiles[name], bands[name]) for name in scores}


def mean_band(table: np.ndarray, *, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED) -> np.ndarray:
    """Stratified-bootstrap CI of the per-point mean over runs of a curve (one task).

    Args:
        table: ``[runs, points]`` values, no NaN (e.g. every run's score at each evaluation frame).
        reps: bootstrap resamples.
        seed: seed of the resampling.

    Returns:
        ``[2, points]``: the low and high bound at :data:`CONFIDENCE`.
    """
    with seeded_global_rng(seed):
        _, intervals = library.get_interval_estimates(
            {"curve": table[:, None, :]}, lambda scores: scores.mean(axis=(0, 1)), reps=reps,
            confidence_interval_size=CONFIDENCE)
    return intervals["curve"]
