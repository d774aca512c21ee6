"""Learning-curve figures (evaluation success and reward against frames, like the paper's Fig. 7)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def plot_learning_curve(history: Sequence[dict[str, Any]], *, path: str | Path | None = None,
                        title: str | None = None, target: float = 0.975) -> Figure:
    """Evaluation success rate (left axis) and average episode reward (right axis) against frames."""
    frames = [h["frames"] for h in history]
    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=110)
    ax.plot(frames, [100 * h["success_rate"] for h in history], "o-", color="tab:green", label="success rate")
    ax.axhline(100 * target, color="tab:green", lw=0.8, ls=":", label=f"{100 * target:.1f} % target")
    ax.set_xlabel("environment frames")
    ax.set_ylabel("evaluation success (%)")
    ax.set_ylim(-2, 102)
    right = ax.twinx()
    right.plot(frames, [h["average_reward"] for h in history], "s--", color="tab:red", ms=3, label="average reward")
    right.set_ylabel("average episode reward")
    lines = ax.get_lines() + right.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    if path is not None:
        from uav_rl.plotting import save_png

        save_png(fig, path)
    plt.close(fig)
    return fig
