"""python -m uav_rl.evaluate: the checkpoint's config as default, overrides on top, evaluation.json."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import ROOT, TINY, make_config
from uav_rl.train import train


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("run")
    train(make_config(*TINY, "env=simple"), run_dir)
    return run_dir / "checkpoints" / "last.pt"


def evaluate(*overrides: str, run_dir: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uav_rl.evaluate", *overrides, f"hydra.run.dir={run_dir}"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


def test_evaluate_uses_stored_config_and_overrides(checkpoint: Path, tmp_path: Path) -> None:
    result = evaluate(f"checkpoint={checkpoint}", "env=dense", "eval.episodes=6", "eval.render=true",
                      run_dir=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    metrics = json.loads((tmp_path / "evaluation.json").read_text())
    assert metrics["env"] == "dense" and metrics["episodes"] == 6 and metrics["algo"] == "fdppo"
    assert metrics["frames"] == 512
    total = sum(metrics[k] for k in ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate"))
    assert total == pytest.approx(1.0)
    assert "| fdppo | dense | 6 |" in result.stdout
    assert (tmp_path / "trajectories.png").is_file()


def test_evaluate_without_overrides_keeps_training_map(checkpoint: Path, tmp_path: Path) -> None:
    result = evaluate(f"checkpoint={checkpoint}", "eval.episodes=4", run_dir=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads((tmp_path / "evaluation.json").read_text())["env"] == "simple"


def test_missing_checkpoint_is_one_line_exit_2(tmp_path: Path) -> None:
    result = evaluate(f"checkpoint={tmp_path / 'none.pt'}", run_dir=tmp_path / "run")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"error: checkpoint='{tmp_path / 'none.pt'}': file not found "
                                                  "(shipped policies, by name: generalist, generalist_charge, generalist_distilled, generalist_patrols, "
                                                  "generalist_sensed, "
                                                  "generalist_shielded, generalist_wind)"]


def test_foreign_file_is_a_clear_error(tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.pt"
    bogus.write_bytes(b"not a checkpoint at all")
    result = evaluate(f"checkpoint={bogus}", run_dir=tmp_path / "run")
    assert result.returncode == 2
    assert "not a readable checkpoint" in result.stderr and "Traceback" not in result.stderr


def test_env_override_changes_the_map_only(tmp_path: Path) -> None:
    run_dir = tmp_path / "paper"
    train(make_config(*TINY, "env=simple", "env.observation=paper", "env.max_steps=50"), run_dir)
    result = evaluate(f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}", "env=simple", "eval.episodes=4",
                      run_dir=tmp_path / "eval")
    assert result.returncode == 0, result.stderr[-2000:]  # paper observation and max_steps kept
    other = evaluate(f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}", "env=dense", "eval.episodes=4",
                     run_dir=tmp_path / "eval2")
    assert other.returncode == 2
    assert other.stderr.startswith("error: env='dense' with observation='paper'") and "Traceback" not in other.stderr


def test_optimality_ratios_against_the_bound_and_the_planner() -> None:
    import torch

    from uav_rl.env import UAVEnv
    from uav_rl.evaluation import EpisodeResults
    from uav_rl.planners import plan, visibility_lower_bound
    from uav_rl.references import optimality

    env = UAVEnv("simple", 2)
    flags = torch.tensor([True, False])
    results = EpisodeResults(success=flags, collision=~flags, out_of_bounds=torch.zeros(2, dtype=torch.bool),
                             timeout=torch.zeros(2, dtype=torch.bool), episode_reward=torch.zeros(2),
                             path_length=torch.tensor([420.0, 30.0]), steps=torch.tensor([28, 2]),
                             mean_abs_omega=torch.zeros(2), initial_heading=torch.tensor([0.785, 3.0]))
    out = optimality(env, results, planner=True)
    bound = visibility_lower_bound(env.map_spec).length
    assert out["path_length_lower_bound"] == pytest.approx(bound, abs=0.01)
    assert out["path_ratio_lower_bound"] == pytest.approx(420.0 / bound)  # the failed episode does not count
    assert out["path_ratio_planner"] == pytest.approx(420.0 / plan(env.map_spec, initial_heading=0.785).path_length)
    assert out["planner_failures"] == 0


def test_evaluate_reports_optimality_keys(checkpoint: Path, tmp_path: Path) -> None:
    result = evaluate(f"checkpoint={checkpoint}", "eval.episodes=4", "eval.planner=true", "shield=true",
                      run_dir=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    metrics = json.loads((tmp_path / "evaluation.json").read_text())
    assert metrics["path_length_lower_bound"] > 341.6  # the straight line to the goal edge; simple has obstacles
    assert {"path_ratio_lower_bound", "path_ratio_planner", "planner_failures"} <= set(metrics)
    assert metrics["path_ratio_lower_bound"] is None or metrics["path_ratio_lower_bound"] >= 1
    assert "path / lower bound" in result.stdout
    assert 0 <= metrics["shield_rate"] <= 1  # flown inside the lookahead shield


def test_gif_render_on_a_moving_map_animates_and_reports_moving_metrics(checkpoint: Path, tmp_path: Path) -> None:
    from PIL import Image

    result = evaluate(f"checkpoint={checkpoint}", "env=mixed_moving", "eval.episodes=3", "eval.render=gif",
                      "eval.gif_episodes=2", run_dir=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    metrics = json.loads((tmp_path / "evaluation.json").read_text())
    assert {"moving_collision_rate", "static_collision_rate", "min_separation", "mean_min_separation"} <= set(metrics)
    assert metrics["min_separation"] is not None
    assert metrics["moving_collision_rate"] + metrics["static_collision_rate"] == pytest.approx(metrics["collision_rate"])
    with Image.open(tmp_path / "trajectories.gif") as gif:
        assert gif.n_frames > 1
    assert (tmp_path / "trajectories.png").is_file()


def test_a_bad_render_mode_is_refused(checkpoint: Path, tmp_path: Path) -> None:
    result = evaluate(f"checkpoint={checkpoint}", "eval.render=mp4", run_dir=tmp_path)
    assert result.returncode == 2
    assert result.stderr.startswith("error: eval.render='mp4': must be one of")
