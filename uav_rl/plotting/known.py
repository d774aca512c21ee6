"""The map a sensed flight knew beside the true one (``env.map_knowledge=sensed``): ``fly``'s ``path.png``."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from uav_rl.env.maps import MapSpec
from uav_rl.plotting.maps import (
    BOUNDS_COLOR,
    FIGURE_SIZE_IN,
    GOAL_COLOR,
    START_COLOR,
    plot_map,
    trajectory_arrays,
    view_extent,
)
from uav_rl.plotting.png import save_png

if TYPE_CHECKING:  # torch: a figure of a known map needs only its arrays
    from uav_rl.env.sensing import KnownCells

KNOWN_CELL_COLOR = "tab:blue"


def draw_known(ax: Any, spec: MapSpec, known: KnownCells) -> None:
    """The known map into ``ax``: the bounds, start and goal, the obstacles known before the flight and the marked
    cells (blue squares)."""
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    ax.add_patch(Rectangle((x_lo, y_lo), x_hi - x_lo, y_hi - y_lo, fill=False, edgecolor=BOUNDS_COLOR, linewidth=1.5))
    prior = known.known_obstacles
    if prior is not None:
        for k, (x, y, r) in enumerate(spec.circles):
            if prior[k]:
                ax.add_patch(Circle((x, y), r, color="0.35", zorder=2))
        for k, (a, b, c, d) in enumerate(spec.rectangles):
            if prior[len(spec.circles) + k]:
                ax.add_patch(Rectangle((a, b), c - a, d - b, color="0.35", zorder=2))
    draw_cells(ax, known)
    ax.add_patch(Circle(spec.goal, spec.goal_radius, color=GOAL_COLOR, alpha=0.45, linewidth=0, zorder=3))
    ax.plot(*spec.start, marker="o", markersize=10, color=START_COLOR, markeredgecolor="darkgreen", zorder=5)


def draw_cells(ax: Any, known: KnownCells) -> None:
    """The marked cells of ``known`` (``cells`` bool) as blue squares."""
    i, j = np.nonzero(np.asarray(known.cells))
    res = known.resolution
    squares = [Rectangle((known.origin[0] + a * res, known.origin[1] + b * res), res, res)
               for a, b in zip(i, j, strict=True)]
    ax.add_collection(PatchCollection(squares, facecolor=KNOWN_CELL_COLOR, edgecolor="none", alpha=0.8, zorder=3))


def plot_known_map(spec: MapSpec, known: KnownCells, trajectories: Sequence[Any] | Any | None = None, *,
                   successes: Sequence[bool] | None = None, path: str | Path | None = None,
                   title: str | None = None) -> Figure:
    """Two panels: the true map with the paths (:func:`~uav_rl.plotting.maps.plot_map`), and the map as the UAV knew it
    when the flight ended (:func:`draw_known`) with the same paths, at the same view."""
    paths = trajectory_arrays(trajectories)
    figure = Figure(figsize=(2 * FIGURE_SIZE_IN[0], FIGURE_SIZE_IN[1]))
    FigureCanvasAgg(figure)
    true_ax, known_ax = figure.subplots(1, 2)
    plot_map(spec, paths, ax=true_ax, successes=successes, title=title)
    draw_known(known_ax, spec, known)
    for points in paths:
        known_ax.plot(points[:, 0], points[:, 1], linestyle="--", linewidth=1.4, color="tab:red", zorder=4)
    (x_lo, x_hi), (y_lo, y_hi) = view_extent(spec, paths)
    known_ax.set_xlim(x_lo, x_hi)
    known_ax.set_ylim(y_lo, y_hi)
    known_ax.set_aspect("equal", adjustable="box")
    known_ax.set_xlabel("x / m")
    known_ax.set_title(f"known at the end: {int(known.cells.sum())} cells of {known.resolution:g} m")
    known_ax.grid(True, color="0.9", linewidth=0.6, zorder=0)
    if path is not None:
        save_png(figure, path)
    return figure
