"""Curves of one run: a training run's evaluations (the paper's Fig. 7) and a distillation's iterations."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uav_rl.plotting.png import save_png


def plot_learning_curve(
    history: Sequence[dict[str, Any]],
    *,
    path: str | Path | None = None,
    title: str | None = None,
    target: float = 0.975,
) -> Figure:
    """Evaluation success rate (left axis) and average episode reward (right axis) against frames (Fig. 7).

    Args:
        history: one dict per evaluation with ``frames``, ``success_rate`` and ``average_reward``.
        path: save the figure there as PNG.
        title: axes title.
        target: the success rate drawn as a dotted line (Table 2's 97.5 %).
    """
    frames = [h["frames"] for h in history]
    figure = Figure(figsize=(6.4, 3.8))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    ax.plot(frames, [100 * h["success_rate"] for h in history], "o-", color="tab:green", label="success rate")
    ax.axhline(100 * target, color="tab:green", lw=0.8, ls=":", label=f"{100 * target:.1f} % target")
    ax.set_xlabel("environment frames")
    ax.set_ylabel("evaluation success (%)")
    ax.set_ylim(-2, 102)
    right = ax.twinx()
    right.plot(frames, [h["average_reward"] for h in history], "s--", color="tab:red", ms=3,
               label="average reward")
    right.set_ylabel("average episode reward")
    lines = ax.get_lines() + right.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    figure.tight_layout()
    if path is not None:
        save_png(figure, path)
    return figure


def plot_distillation(
    history: Sequence[dict[str, Any]],
    *,
    teacher: dict[str, Any] | None = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """A distillation's evaluations (``python -m uav_rl.distil``): mean path of the successful episodes (left) and
    success rate (right) per iteration (0: the policy it started from), the teacher's as dashed lines.

    Args:
        history: one dict per evaluation with ``iteration``, ``success_rate`` and ``path_length`` (m or None).
        teacher: the refiner's evaluation over the starting policy (same keys but ``iteration``), or None.
        path: save the figure there as PNG.
        title: figure title.
    """
    iterations = [h["iteration"] for h in history]
    figure = Figure(figsize=(8.0, 3.4))
    FigureCanvasAgg(figure)
    length, success = figure.subplots(1, 2)
    panels = ((length, "path_length", 1.0, "mean path of the successes (m)"),
              (success, "success_rate", 100.0, "success (%)"))
    for ax, key, scale, label in panels:
        values = [np.nan if h[key] is None else scale * h[key] for h in history]
        ax.plot(iterations, values, "o-", color="tab:blue", label="policy")
        if teacher is not None and teacher.get(key) is not None:
            ax.axhline(scale * teacher[key], color="tab:orange", ls="--", lw=1.0, label="refiner over the start")
        ax.set_xlabel("DAgger iteration")
        ax.set_ylabel(label)
        if key == "success_rate":  # 100 % flat is a line at the top, not the middle of an empty axis
            ax.set_ylim(min(95.0, np.nanmin(values) - 2.0), 100.5)
        ax.grid(alpha=0.3)
    length.legend(fontsize=8)
    if title:
        figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    if path is not None:
        save_png(figure, path)
    return figure
