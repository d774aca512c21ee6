"""A sensed flight's map (issue #33): the true map beside what the UAV knew of it, each with the paths flown."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Patch, Rectangle

from uav_rl.env.maps import MapSpec
from uav_rl.plotting.maps import FIGURE_SIZE_IN, plot_map
from uav_rl.plotting.png import save_png

KNOWN_COLOR = "tab:orange"
"""The known map's boxes (known obstacles and marked cells), drawn over the true obstacles."""
KNOWN_ALPHA = 0.75
"""Their opacity: the true obstacles show through where the UAV never looked."""


def plot_known_map(spec: MapSpec, known_circles: np.ndarray | Sequence[Sequence[float]],
                   known_boxes: np.ndarray | Sequence[Sequence[float]], trajectories: Sequence[Any] | Any | None = None, *, path: str | Path | None = None,
                   title: str | None = None, successes: Sequence[bool] | None = None) -> Figure:
    """Two panels: the true map with the paths, and the same with the known map's boxes over it.

    Args:
        spec: the true map.
        known_circles: ``[C, 3]`` (x, y, r), m: the circles the UAV knew.
        known_boxes: ``[B, 4]`` (x_lo, y_lo, x_hi, y_hi), m: the boxes it knew (known rectangles and its marked
            cells, :func:`uav_rl.env.sensing.known_world`).
        trajectories: paths as ``[T, 2]`` arrays or tensors.
        path: save the figure there as PNG.
        title: the figure's title.
        successes: one flag per trajectory.

    Returns:
        The figure.
    """
    circles = np.asarray(known_circles, dtype=float).reshape(-1, 3)
    boxes = np.asarray(known_boxes, dtype=float).reshape(-1, 4)
    width, height = FIGURE_SIZE_IN
    figure = Figure(figsize=(2 * width, height), layout="constrained")
    FigureCanvasAgg(figure)
    true_ax, known_ax = figure.subplots(1, 2)
    plot_map(spec, trajectories, ax=true_ax, title="true map", successes=successes)
    plot_map(spec, trajectories, ax=known_ax, title="known map", successes=successes)
    style: dict[str, Any] = {"color": KNOWN_COLOR, "alpha": KNOWN_ALPHA, "linewidth": 0, "zorder": 2.5}
    for x, y, radius in circles:
        known_ax.add_patch(Circle((x, y), radius, **style))
    for x0, y0, x1, y1 in boxes:
        known_ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, **style))
    legend = known_ax.get_legend()
    handles = [] if legend is None else list(legend.legend_handles)
    handles.append(Patch(color=KNOWN_COLOR, alpha=KNOWN_ALPHA, label="known"))
    known_ax.legend(handles=handles, loc="best", fontsize="small", framealpha=0.85)
    if title is not None:
        figure.suptitle(title)
    if path is not None:
        save_png(figure, path)
    return figure


__all__ = ["KNOWN_ALPHA", "KNOWN_COLOR", "plot_known_map"]
