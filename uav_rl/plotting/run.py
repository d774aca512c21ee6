"""The figures of evaluated episodes: a finished training run's learning_curve.png and trajectories.png, and the
evaluation paths ``python -m uav_rl.evaluate`` draws."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from uav_rl.config import EvalConfig
from uav_rl.env import UAVEnv
from uav_rl.evaluation import EpisodeResults, Evaluator
from uav_rl.plotting.episodes import plot_episodes
from uav_rl.plotting.training import plot_learning_curve


def plot_flown_paths(env: UAVEnv, episodes: EpisodeResults, *, count: int, path: Path, title: str) -> Figure:
    """The first ``count`` paths of ``episodes`` on ``env``'s map; on a random map env 0's path on env 0's layout
    only (every env flies its own: the one ``episodes`` kept, which is the layout flown also where the episodes were
    flown in another process's env)."""
    count = 1 if env.is_random else count
    layout = episodes.layout if episodes.layout is not None else env.layout(0)
    return plot_episodes(layout, episodes.trajectories[:count], episodes.success[:count].tolist(), path=path,
                         title=title)


def plot_training_run(evaluator: Evaluator, eval_config: EvalConfig, *, run_dir: Path, algo: str, title: str) -> None:
    """learning_curve.png (success over frames, the ``eval.target_success`` line) and trajectories.png (the last
    evaluation's first ``eval.trajectories`` paths)."""
    plot_learning_curve(evaluator.history, path=run_dir / "learning_curve.png", target=eval_config.target_success,
                        title=title)
    if evaluator.last_episodes is not None:
        plot_flown_paths(evaluator.env, evaluator.last_episodes, count=eval_config.trajectories,
                         path=run_dir / "trajectories.png", title=f"{algo}: evaluation paths")
