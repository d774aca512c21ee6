"""Matplotlib figures of the UAV world: obstacles, start, goal and flown paths (the paper's Fig. 6, 8, 10).

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas directly, never through ``pyplot``:
no global figure registry to leak from and no backend switch imposed on the caller. The env code never
imports this module; the gymnasium adapter (``uav_rl.gym``) sits above it.
"""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from uav_rl.env.maps import MapSpec, load_map

FIGURE_SIZE_IN = (6.0, 6.0)
"""Size of a new :func:`plot_map` figure, inches."""
SAVE_DPI = 150
"""Resolution of saved PNGs, dots per inch."""
RENDER_SIZE_IN = (4.0, 4.0)
"""Size of a :func:`render_rgb` frame, inches (400 x 400 pixels at ``RENDER_DPI``)."""
RENDER_DPI = 100
"""Resolution of :func:`render_rgb` frames, dots per inch."""
ZOOM_MARGIN_FRACTION = 0.08
"""Margin around the drawn content, as a fraction of its larger side."""
ZOOM_MARGIN_MIN_M = 15.0
"""Smallest margin around the drawn content, m (one decision at 15 m/s)."""

OBSTACLE_COLOR = "black"
START_COLOR = "tab:green"
GOAL_COLOR = "tab:red"
PATH_COLOR = "red"
FAILED_PATH_COLOR = "0.45"
BOUNDS_COLOR = "0.3"
MOVING_COLOR = "tab:purple"
GIF_MAX_FRAMES = 120
"""Most frames of an animated GIF; longer episodes are drawn every k-th decision."""
GIF_FPS = 10


def plot_map(
    map: MapSpec | str | Path | dict[str, Any],
    trajectories: Sequence[Any] | Any | None = None,
    *,
    ax: Axes | None = None,
    path: str | Path | None = None,
    title: str | None = None,
    successes: Sequence[bool] | None = None,
    time: float = 0.0,
) -> Figure:
    """Draw a layout and flown paths in the style of the paper's Fig. 6, 8 and 10.

    Black obstacles, a green start circle, the red goal area with a star at its centre, the bounds frame
    and red dashed paths; moving obstacles are purple discs where they are at ``time`` s, on their dotted
    patrol lines. The view is zoomed to the obstacles, start, goal and paths (with a margin), not the
    whole bounds, at equal aspect.

    Args:
        map: a :class:`MapSpec` or anything :func:`uav_rl.env.load_map` accepts except ``"random"``
            (a generator, not a layout: pass ``env.layout(i)`` instead).
        trajectories: paths as ``[T, 2]`` arrays or tensors (a list of them, or one ``[B, T, 2]`` array).
        ax: draw into these axes instead of a new figure.
        path: save the figure there as PNG (written to a temporary name, then renamed).
        title: axes title; defaults to the map's name.
        successes: one flag per trajectory; failed paths are drawn grey and end in a cross.
        time: episode time at which moving obstacles are drawn, s.

    Returns:
        The figure holding the axes.

    Raises:
        uav_rl.env.MapError: an invalid map.
        ValueError: ``"random"``, a trajectory not of shape ``[T, 2]``, or ``successes`` of the wrong length.
    """
    spec = _layout(map)
    paths = _trajectories(trajectories)
    if successes is not None and len(successes) != len(paths):
        raise ValueError(f"successes: {len(successes)} flags for {len(paths)} trajectories")

    if ax is None:
        figure = Figure(figsize=FIGURE_SIZE_IN)
        FigureCanvasAgg(figure)
        ax = figure.add_subplot()
    else:
        figure = ax.figure  # type: ignore[assignment]

    _draw_layout(ax, spec, time)
    _draw_paths(ax, paths, successes)
    (x_lo, x_hi), (y_lo, y_hi) = _extent(spec, paths)
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x / m")
    ax.set_ylabel("y / m")
    ax.set_title(title if title is not None else spec.name)
    ax.grid(True, color="0.9", linewidth=0.6, zorder=0)
    _legend(ax, paths, successes, moving=bool(spec.moving))

    if path is not None:
        save_png(figure, path)
    return figure


def render_rgb(
    map: MapSpec | str | Path | dict[str, Any], trajectories: Sequence[Any] | Any | None = None
) -> np.ndarray:
    """The :func:`plot_map` picture as an RGB frame ``[H, W, 3]`` uint8 (for ``render_mode="rgb_array"``)."""
    figure = Figure(figsize=RENDER_SIZE_IN, dpi=RENDER_DPI)
    canvas = FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    plot_map(map, trajectories, ax=ax)
    figure.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def plot_episodes(
    layout: MapSpec,
    trajectories: Sequence[Any],
    successes: Sequence[bool],
    *,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Flown paths (``[T + 1, 2]`` each) over the layout they flew, red when successful (trajectories.png).

    Every path must belong to ``layout``: on a random map, where each env flies its own layout, pass one
    env's path with that env's layout.
    """
    if len(trajectories) != len(successes):
        raise ValueError(f"plot_episodes: {len(trajectories)} trajectories but {len(successes)} success flags")
    return plot_map(layout, trajectories=list(trajectories), successes=list(successes), path=path, title=title)


def animate_episodes(
    layout: MapSpec,
    trajectories: Sequence[Any],
    successes: Sequence[bool],
    *,
    path: str | Path,
    dt: float = 1.0,
    title: str | None = None,
    fps: int = GIF_FPS,
) -> Path:
    """An animated GIF of flown paths over ``layout`` with its moving obstacles moving (matplotlib + Pillow).

    One frame per decision (every k-th when an episode is longer than ``GIF_MAX_FRAMES``): each path grows to
    where its UAV is at that time, a dot marks the UAV, and the patrols are drawn where they are then. As
    :func:`plot_episodes`, every path must belong to ``layout``.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    if len(trajectories) != len(successes):
        raise ValueError(f"animate_episodes: {len(trajectories)} trajectories but {len(successes)} success flags")
    paths = _trajectories(list(trajectories))
    steps = max((len(p) for p in paths), default=1)
    stride = max(1, math.ceil(steps / GIF_MAX_FRAMES))
    frames = list(range(0, steps, stride))
    if frames[-1] != steps - 1:
        frames.append(steps - 1)
    figure = Figure(figsize=RENDER_SIZE_IN, dpi=RENDER_DPI)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    extent = _extent(layout, paths)
    name = title if title is not None else layout.name

    def draw(frame: int) -> list[Any]:
        ax.clear()
        flown = [p[: frame + 1] for p in paths]
        plot_map(layout, flown, ax=ax, successes=[bool(f) for f in successes], time=frame * dt,
                 title=f"{name}  t = {frame * dt:.0f} s")
        for points in flown:
            ax.plot(*points[-1], marker="o", markersize=4, color="black", zorder=6)
        ax.set_xlim(*extent[0])
        ax.set_ylim(*extent[1])
        legend = ax.get_legend()
        if legend is not None:  # it would jump from corner to corner between frames
            legend.remove()
        return []

    figure.subplots_adjust(left=0.16, right=0.97, bottom=0.11, top=0.92)
    animation = FuncAnimation(figure, draw, frames=frames, blit=False)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    partial = target.with_name(f".{target.stem}.{uuid.uuid4().hex}.partial.gif")
    try:
        animation.save(str(partial), writer=PillowWriter(fps=fps))
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    return target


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


def save_png(figure: Figure, path: str | Path) -> None:
    """Write ``figure`` to ``path`` as PNG atomically: a temporary file in the same folder, then a rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Not mkstemp: its 0600 mode would survive the rename; savefig creates the file with the umask's mode.
    temporary = target.with_name(f".{target.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        figure.savefig(temporary, format="png", dpi=SAVE_DPI, bbox_inches="tight")
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def _layout(map: MapSpec | str | Path | dict[str, Any]) -> MapSpec:
    spec = load_map(map)
    if not isinstance(spec, MapSpec):
        raise ValueError(
            f"map={map!r}: the random map is a generator, not a layout; plot env.layout(index) instead"
        )
    return spec


def _trajectories(trajectories: Sequence[Any] | Any | None) -> list[np.ndarray]:
    if trajectories is None:
        return []
    if hasattr(trajectories, "ndim") and trajectories.ndim in (2, 3):  # one [T, 2] or a batch [B, T, 2]
        trajectories = [trajectories] if trajectories.ndim == 2 else list(trajectories)
    paths = []
    for i, trajectory in enumerate(trajectories):
        if hasattr(trajectory, "detach"):  # a torch tensor, on any device
            trajectory = trajectory.detach().cpu().numpy()
        points = np.asarray(trajectory, dtype=np.float64)
        if points.ndim != 2 or points.shape[-1] != 2:
            raise ValueError(f"trajectories[{i}]: shape {tuple(points.shape)}, expected [T, 2]")
        paths.append(points)
    return paths


def _draw_layout(ax: Axes, spec: MapSpec, time: float = 0.0) -> None:
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    ax.add_patch(
        Rectangle((x_lo, y_lo), x_hi - x_lo, y_hi - y_lo, fill=False, edgecolor=BOUNDS_COLOR, linewidth=1.5, zorder=1)
    )
    for x, y, radius in spec.circles:
        ax.add_patch(Circle((x, y), radius, color=OBSTACLE_COLOR, zorder=2))
    for x0, y0, x1, y1 in spec.rectangles:
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, color=OBSTACLE_COLOR, zorder=2))
    for obstacle in spec.moving:
        cycle = np.asarray(obstacle.cycle())
        ax.plot(cycle[:, 0], cycle[:, 1], linestyle=":", linewidth=1.0, color=MOVING_COLOR, zorder=2)
        ax.add_patch(Circle(obstacle.position(time), obstacle.radius, color=MOVING_COLOR, alpha=0.8, zorder=3))
    ax.add_patch(Circle(spec.goal, spec.goal_radius, color=GOAL_COLOR, alpha=0.45, linewidth=0, zorder=3))
    ax.plot(*spec.goal, marker="*", markersize=11, color=GOAL_COLOR, markeredgecolor="darkred", zorder=5)
    ax.plot(*spec.start, marker="o", markersize=10, color=START_COLOR, markeredgecolor="darkgreen", zorder=5)


def _draw_paths(ax: Axes, paths: list[np.ndarray], successes: Sequence[bool] | None) -> None:
    for i, points in enumerate(paths):
        succeeded = True if successes is None else bool(successes[i])
        color = PATH_COLOR if succeeded else FAILED_PATH_COLOR
        ax.plot(points[:, 0], points[:, 1], linestyle="--", linewidth=1.4, color=color, zorder=4)
        if not succeeded and len(points):
            ax.plot(*points[-1], marker="x", markersize=8, color=color, zorder=4)


def _legend(ax: Axes, paths: list[np.ndarray], successes: Sequence[bool] | None, moving: bool = False) -> None:
    handles = [
        Line2D([], [], marker="o", linestyle="", color=START_COLOR, markeredgecolor="darkgreen", label="start"),
        Line2D([], [], marker="*", linestyle="", color=GOAL_COLOR, markersize=12, label="goal area"),
    ]
    if moving:
        handles.append(Line2D([], [], marker="o", linestyle=":", color=MOVING_COLOR, label="moving obstacle"))
    if paths and successes is None:
        handles.append(Line2D([], [], linestyle="--", color=PATH_COLOR, label="path"))
    elif paths:
        succeeded = sum(bool(flag) for flag in successes)  # type: ignore[union-attr]
        if succeeded:
            handles.append(Line2D([], [], linestyle="--", color=PATH_COLOR, label=f"success ({succeeded}/{len(paths)})"))
        if succeeded < len(paths):
            label = f"failure ({len(paths) - succeeded}/{len(paths)})"
            handles.append(Line2D([], [], linestyle="--", marker="x", color=FAILED_PATH_COLOR, label=label))
    ax.legend(handles=handles, loc="best", fontsize="small", framealpha=0.85)


def _extent(spec: MapSpec, paths: list[np.ndarray]) -> tuple[tuple[float, float], tuple[float, float]]:
    """The box around obstacles, start, goal and paths, grown by the margin."""
    lows = [np.asarray(spec.start), np.asarray(spec.goal) - spec.goal_radius]
    highs = [np.asarray(spec.start), np.asarray(spec.goal) + spec.goal_radius]
    for x, y, radius in spec.circles:
        lows.append(np.array([x - radius, y - radius]))
        highs.append(np.array([x + radius, y + radius]))
    for x0, y0, x1, y1 in spec.rectangles:
        lows.append(np.array([x0, y0]))
        highs.append(np.array([x1, y1]))
    for obstacle in spec.moving:
        points = np.asarray(obstacle.waypoints)
        lows.append(points.min(axis=0) - obstacle.radius)
        highs.append(points.max(axis=0) + obstacle.radius)
    for points in paths:
        finite = points[np.isfinite(points).all(axis=-1)]
        if len(finite):
            lows.append(finite.min(axis=0))
            highs.append(finite.max(axis=0))
    low, high = np.min(lows, axis=0), np.max(highs, axis=0)
    margin = max(ZOOM_MARGIN_FRACTION * float(np.max(high - low)), ZOOM_MARGIN_MIN_M)
    return (float(low[0] - margin), float(high[0] + margin)), (float(low[1] - margin), float(high[1] + margin))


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


def plot_suite(panels: Sequence[tuple[MapSpec, Sequence[Any], Sequence[bool], str]], *, path: str | Path,
               columns: int = 6) -> Figure:
    """One panel per map (layout, paths, success flags, title), in a grid of ``columns`` (benchmark.png)."""
    columns = max(1, min(columns, len(panels)))
    rows = max(1, math.ceil(len(panels) / columns))
    figure = Figure(figsize=(2.2 * columns, 2.2 * rows))
    FigureCanvasAgg(figure)
    for index, (spec, trajectories, successes, title) in enumerate(panels):
        ax = figure.add_subplot(rows, columns, index + 1)
        plot_map(spec, trajectories=list(trajectories), successes=list(successes), ax=ax, title=title)
        ax.set_xlabel("")
        ax.set_ylabel("")
        ax.tick_params(labelsize=6)
        ax.title.set_fontsize(8)
        legend = ax.get_legend()
        if legend is not None:
            legend.remove()
    figure.tight_layout()
    save_png(figure, path)
    return figure
