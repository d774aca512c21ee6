"""Groups of runs compared: mean curves with confidence bands and performance profiles (``uav_rl.compare``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from uav_rl.plotting.png import SAVE_DPI, save_png

PROFILE_SIZE_PX = (900, 600)
"""Width and height of a :func:`plot_performance_profile` PNG, pixels."""
PROFILE_MIN_SIZE_PX = (480, 320)
"""The smallest :func:`plot_performance_profile` PNG, pixels: its title and axis labels fit from there up."""


@dataclass(frozen=True)
class BandedCurve:
    """A curve over runs with a confidence band, as :func:`plot_curves` and :func:`plot_performance_profile` draw it.

    Attributes:
        x: ``[points]`` abscissae of the curve (frames, thresholds τ).
        y: ``[points]`` the curve (a mean over runs, a fraction of runs).
        band_x: the abscissae where the band is known (a subset of ``x``, possibly empty).
        band: ``[2, len(band_x)]`` the low and high bound there.
        runs: how many runs the curve is over (shown in the legend).
    """

    x: np.ndarray
    y: np.ndarray
    band_x: np.ndarray
    band: np.ndarray
    runs: int


def plot_curves(
    success: Mapping[str, BandedCurve],
    reward: Mapping[str, BandedCurve],
    path: str | Path,
    *,
    title: str | None = None,
) -> Figure:
    """Evaluation success (%, left) and average reward (right) against frames: one line and band per group.

    Args:
        success: group -> its success-rate curve, %.
        reward: group -> its average-reward curve.
        path: the PNG to write.
        title: the figure's title (say what the band is).

    Returns:
        The figure.
    """
    figure = Figure(figsize=(11, 4))
    FigureCanvasAgg(figure)
    left, right = figure.subplots(1, 2)
    for ax, curves in ((left, success), (right, reward)):
        for name, curve in curves.items():
            _draw_banded(ax, name, curve)
        ax.set_xlabel("environment frames")
        ax.grid(alpha=0.3)
    left.set_ylabel("evaluation success (%)")
    right.set_ylabel("average episode reward")
    if success:
        left.legend(fontsize=7, loc="lower right")
    if title:
        figure.suptitle(title)
    figure.tight_layout()
    save_png(figure, path)
    return figure


def plot_performance_profile(
    profiles: Mapping[str, BandedCurve],
    path: str | Path,
    *,
    size_px: tuple[int, int] = PROFILE_SIZE_PX,
    title: str | None = None,
) -> Figure:
    """Performance profiles (fraction of runs whose success rate exceeds τ, against τ in %) with their bands.

    Drawn on our own axes rather than by ``rliable.plot_utils``, which imports pyplot and seaborn.

    Args:
        profiles: group -> its profile over τ (%).
        path: the PNG to write, exactly ``size_px``.
        size_px: width and height of the PNG, pixels; at least :data:`PROFILE_MIN_SIZE_PX`.
        title: the figure's title (say what the band is).

    Returns:
        The figure.

    Raises:
        ValueError: ``size_px`` below :data:`PROFILE_MIN_SIZE_PX`.
    """
    # save_png crops to the drawn content and pads it by savefig.pad_inches: a frame at the figure's edge
    # makes the crop the whole figure, so the figure is the asked size less the pad (+ 1/4 pixel so that
    # truncating to whole pixels cannot lose one). The texts fit from PROFILE_MIN_SIZE_PX up; the legend is
    # kept out of the crop, so a legend too wide for a small figure is cut rather than growing the PNG.
    if size_px[0] < PROFILE_MIN_SIZE_PX[0] or size_px[1] < PROFILE_MIN_SIZE_PX[1]:
        raise ValueError(f"size_px={size_px}: at least {PROFILE_MIN_SIZE_PX} pixels")
    pad = 2 * float(matplotlib.rcParams["savefig.pad_inches"])
    figure = Figure(figsize=tuple((pixels + 0.25) / SAVE_DPI - pad for pixels in size_px), layout="constrained")
    FigureCanvasAgg(figure)
    figure.add_artist(Rectangle((0, 0), 1, 1, transform=figure.transFigure, fill=False, edgecolor="0.85",
                                linewidth=1))
    ax = figure.add_subplot()
    for name, curve in profiles.items():
        _draw_banded(ax, name, curve)
    ax.set_xlabel("success rate τ (%)", fontsize="small")
    ax.set_ylabel("fraction of runs > τ", fontsize="small")
    ax.tick_params(labelsize="small")
    ax.set_xlim(0, 100)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    if profiles:
        ax.legend(fontsize="x-small", loc="lower left").set_in_layout(False)
    if title:
        figure.suptitle(title, fontsize="small")
    save_png(figure, path)
    return figure


def _draw_banded(ax: Axes, name: str, curve: BandedCurve) -> None:
    (line,) = ax.plot(curve.x, curve.y, label=f"{name} (n={curve.runs})")
    if len(curve.band_x):
        ax.fill_between(curve.band_x, curve.band[0], curve.band[1], color=line.get_color(), alpha=0.2)
