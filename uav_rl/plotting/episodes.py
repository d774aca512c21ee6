"""Evaluated episodes over their layouts: one figure of paths, an animated GIF, a grid of a suite's maps."""

from __future__ import annotations

import math
import os
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uav_rl.env.maps import MapSpec
from uav_rl.plotting.known import draw_cells
from uav_rl.plotting.maps import RENDER_DPI, RENDER_SIZE_IN, plot_map, trajectory_arrays, view_extent
from uav_rl.plotting.png import save_png

if TYPE_CHECKING:  # torch: a figure of a known map needs only its arrays
    from uav_rl.env.sensing import KnownCells

GIF_MAX_FRAMES = 120
"""Most frames of an animated GIF; longer episodes are drawn every k-th decision."""
GIF_FPS = 10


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
    known: KnownCells | None = None,
) -> Path:
    """An animated GIF of flown paths over ``layout`` with its moving obstacles moving (matplotlib + Pillow).

    One frame per decision (every k-th when an episode is longer than ``GIF_MAX_FRAMES``): each path grows to
    where its UAV is at that time, a dot marks the UAV, and the patrols are drawn where they are then. As
    :func:`plot_episodes`, every path must belong to ``layout``. ``known`` (a sensed flight; its ``cells`` the
    decision at which each cell became known, -1: never): the cells the first episode's UAV knew at each frame, over
    the map.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    if len(trajectories) != len(successes):
        raise ValueError(f"animate_episodes: {len(trajectories)} trajectories but {len(successes)} success flags")
    paths = trajectory_arrays(list(trajectories))
    steps = max((len(p) for p in paths), default=1)
    stride = max(1, math.ceil(steps / GIF_MAX_FRAMES))
    frames = list(range(0, steps, stride))
    if frames[-1] != steps - 1:
        frames.append(steps - 1)
    figure = Figure(figsize=RENDER_SIZE_IN, dpi=RENDER_DPI)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    extent = view_extent(layout, paths)
    name = title if title is not None else layout.name

    def draw(frame: int) -> list[Any]:
        ax.clear()
        flown = [p[: frame + 1] for p in paths]
        plot_map(layout, flown, ax=ax, successes=[bool(f) for f in successes], time=frame * dt,
                 title=f"{name}  t = {frame * dt:.0f} s")
        for points in flown:
            ax.plot(*points[-1], marker="o", markersize=4, color="black", zorder=6)
        if known is not None:  # the map filling in
            draw_cells(ax, known._replace(cells=(known.cells >= 0) & (known.cells <= frame)))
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
