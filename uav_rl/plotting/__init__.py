"""Matplotlib figures of the UAV world: obstacles, start, goal and flown paths (the paper's Fig. 6, 8, 10).

Figures are built on ``matplotlib.figure.Figure`` with the Agg canvas directly, never through ``pyplot``:
no global figure registry to leak from and no backend switch imposed on the caller. The env code never
imports this package; the gymnasium adapter (``uav_rl.gym``) sits above it.

One module per kind of figure: ``maps`` (a layout and its paths, an RGB frame), ``episodes`` (evaluated
episodes, their GIF, a suite's grid), ``training`` (a run's learning curve, a distillation), ``comparison``
(groups of runs: banded curves, performance profiles), ``run`` (a training run's figures); ``png`` saves them all.
The figures need matplotlib and numpy only; ``run``'s (which fly evaluation episodes: torch) are imported when
first named, so that ``python -m uav_rl.fly`` draws its path without torch.
"""

from typing import TYPE_CHECKING, Any

from uav_rl.plotting.comparison import (
    PROFILE_MIN_SIZE_PX,
    PROFILE_SIZE_PX,
    BandedCurve,
    plot_curves,
    plot_performance_profile,
)
from uav_rl.plotting.episodes import GIF_FPS, GIF_MAX_FRAMES, animate_episodes, plot_episodes, plot_suite
from uav_rl.plotting.known import plot_known_map
from uav_rl.plotting.maps import (
    BOUNDS_COLOR,
    FAILED_PATH_COLOR,
    FIGURE_SIZE_IN,
    GOAL_COLOR,
    MOVING_COLOR,
    OBSTACLE_COLOR,
    PATH_COLOR,
    RENDER_DPI,
    RENDER_SIZE_IN,
    START_COLOR,
    ZOOM_MARGIN_FRACTION,
    ZOOM_MARGIN_MIN_M,
    plot_map,
    render_rgb,
)
from uav_rl.plotting.png import SAVE_DPI, save_png
from uav_rl.plotting.training import plot_distillation, plot_learning_curve

if TYPE_CHECKING:
    from uav_rl.plotting.run import plot_flown_paths, plot_training_run

__all__ = [
    "BOUNDS_COLOR",
    "FAILED_PATH_COLOR",
    "FIGURE_SIZE_IN",
    "GIF_FPS",
    "GIF_MAX_FRAMES",
    "GOAL_COLOR",
    "MOVING_COLOR",
    "OBSTACLE_COLOR",
    "PATH_COLOR",
    "PROFILE_MIN_SIZE_PX",
    "PROFILE_SIZE_PX",
    "RENDER_DPI",
    "RENDER_SIZE_IN",
    "SAVE_DPI",
    "START_COLOR",
    "ZOOM_MARGIN_FRACTION",
    "ZOOM_MARGIN_MIN_M",
    "BandedCurve",
    "animate_episodes",
    "plot_curves",
    "plot_distillation",
    "plot_episodes",
    "plot_flown_paths",
    "plot_known_map",
    "plot_learning_curve",
    "plot_map",
    "plot_performance_profile",
    "plot_suite",
    "plot_training_run",
    "render_rgb",
    "save_png",
]


def __getattr__(name: str) -> Any:
    # Lazy for start-up cost only (see the module docstring).
    if name in ("plot_flown_paths", "plot_training_run"):
        from uav_rl.plotting import run

        return getattr(run, name)
    raise AttributeError(f"module 'uav_rl.plotting' has no attribute {name!r}")
