"""A layout and its flown paths in the style of the paper's Fig. 6, 8 and 10, as a figure or an RGB frame."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from uav_rl.env.maps import MapSpec, load_map
from uav_rl.plotting.png import save_png

FIGURE_SIZE_IN = (6.0, 6.0)
"""Size of a new :func:`plot_map` figure, inches."""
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
    paths = trajectory_arrays(trajectories)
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
    (x_lo, x_hi), (y_lo, y_hi) = view_extent(spec, paths)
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


def _layout(map: MapSpec | str | Path | dict[str, Any]) -> MapSpec:
    spec = load_map(map)
    if not isinstance(spec, MapSpec):
        raise ValueError(
            f"map={map!r}: the random map is a generator, not a layout; plot env.layout(index) instead"
        )
    return spec


def trajectory_arrays(trajectories: Sequence[Any] | Any | None) -> list[np.ndarray]:
    """Paths as float64 ``[T, 2]`` arrays from one array, a ``[B, T, 2]`` batch or a list (tensors on any device).

    Raises:
        ValueError: a trajectory not of shape ``[T, 2]``.
    """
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


def view_extent(spec: MapSpec, paths: list[np.ndarray]) -> tuple[tuple[float, float], tuple[float, float]]:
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
