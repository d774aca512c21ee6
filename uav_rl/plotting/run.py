"""The figures a finished training run leaves in its run dir: learning_curve.png and trajectories.png."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from uav_rl.env import UAVEnv
from uav_rl.evaluation import EpisodeResults
from uav_rl.plotting.episodes import plot_episodes
from uav_rl.plotting.training import plot_learning_curve


def plot_training_run(history: list[dict[str, Any]], episodes: EpisodeResults | None, eval_env: UAVEnv, *,
                      run_dir: Path, target: float, trajectories: int, algo: str, title: str) -> None:
    """learning_curve.png (success over frames, the ``target`` line) and trajectories.png (the last evaluation's
    first ``trajectories`` paths; on a random map env 0's path on env 0's layout, as every env flies its own)."""
    plot_learning_curve(history, path=run_dir / "learning_curve.png", target=target, title=title)
    if episodes is not None:
        count = 1 if eval_env.is_random else trajectories
        plot_episodes(eval_env.layout(0), episodes.trajectories[:count], episodes.success[:count].tolist(),
                      path=run_dir / "trajectories.png", title=f"{algo}: evaluation paths")
