"""Hybrid A*: finds flyable paths the env itself accepts, never shorter than the straight line."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.helpers import ROOT
from uav_rl.env import EnvConfig, MapSpec, UAVEnv, load_map
from uav_rl.planners import PlannerConfig, plan

OPEN = MapSpec(goal=(150.0, 0.0), circles=(), rectangles=(), name="open")
WALL = MapSpec(goal=(150.0, 0.0), circles=((75.0, 0.0, 30.0),), name="wall")


def replay(spec: MapSpec, heading: float, yaw_rates: list[float]) -> dict:
    """Fly the planned yaw rates through the env and report its final flags."""
    env = UAVEnv(spec, 1, seed=0, initial_heading=heading)
    td = env.reset()
    for rate in yaw_rates:
        td["action"] = torch.tensor([[rate]])
        out = env.step(td)["next"]
        if out["done"].item():
            return {key: bool(out[key].item()) for key in ("success", "collision", "out_of_bounds")} | {
                "path_length": float(out["flown_path_length"].item()),
                "decision_path_length": float(out["path_length"].item())}
        td = out
    return {"success": False, "collision": False, "out_of_bounds": False, "path_length": math.nan}


def test_open_field_straight_ahead_is_straight() -> None:
    result = plan(OPEN, initial_heading=0.0)
    assert result.success
    # Goal circle edge at 138 m: ten 15 m steps reach x = 150 - 12 within the tenth step (135 -> 150); the length
    # flown stops there, the whole decisions count the tenth in full.
    assert result.path_length == pytest.approx(150 - 12, abs=1e-3)
    assert result.decision_path_length == pytest.approx(15.0 * math.ceil((150 - 12) / 15))
    assert len(result.yaw_rates) == 10 and len(result.path) == 11


def test_planned_path_is_accepted_by_the_env() -> None:
    for heading in (0.0, math.pi / 2, math.pi):
        result = plan(WALL, initial_heading=heading)
        assert result.success, heading
        outcome = replay(WALL, heading, result.yaw_rates)
        assert outcome["success"] and not outcome["collision"]
        assert outcome["path_length"] == pytest.approx(result.path_length)
        assert outcome["decision_path_length"] == pytest.approx(result.decision_path_length)
        # Around the obstacle, never shorter than the straight line to the goal circle.
        assert result.path_length >= 150 - 12


def test_exact_search_is_no_longer_than_batched() -> None:
    exact = plan(WALL, initial_heading=math.pi / 2, config=PlannerConfig(batch_size=1))
    batched = plan(WALL, initial_heading=math.pi / 2, config=PlannerConfig(batch_size=32))
    assert exact.success and batched.success
    assert exact.path_length <= batched.path_length


def test_enclosed_goal_has_no_path() -> None:
    boxed = MapSpec(goal=(150.0, 0.0), rectangles=((120, -40, 125, 40), (175, -40, 180, 40), (120, 35, 180, 40),
                                                    (120, -40, 180, -35)), name="boxed")
    result = plan(boxed, initial_heading=0.0, env_config=EnvConfig(max_steps=30),
                  config=PlannerConfig(max_expansions=20_000))
    assert not result.success and result.path_length is None


def test_plan_cli_writes_plan_json(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "uav_rl.plan", "env=simple", "env.initial_heading=0.785",
                          f"hydra.run.dir={tmp_path}"], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads((tmp_path / "plan.json").read_text())
    assert report["success"] is True
    assert report["path_length"] >= report["lower_bound"] >= math.dist((0, 0), (250, 250)) - 12
    assert report["lower_bound_path"][0] == [0.0, 0.0] and report["lower_bound_path"][-1] == [250.0, 250.0]
    assert report["plan_time_s"] > 0
    assert (tmp_path / "plan.png").is_file()


def test_plan_cli_rejects_random_map(tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, "-m", "uav_rl.plan", "env=random", f"hydra.run.dir={tmp_path / 'r'}"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert run.returncode == 2
    assert run.stderr.strip().startswith("error: env.map='random'")


def test_the_planner_ignores_observation_and_shaping_settings() -> None:
    spec = WALL
    plain = plan(spec, initial_heading=0.5)
    geodesic = plan(spec, initial_heading=0.5,
                    env_config=EnvConfig(observation="sensor_geodesic", reward={"shaping": "geodesic"}))
    assert geodesic.success and geodesic.path_length == plain.path_length


def test_space_time_search_avoids_a_patrol_the_static_search_flies_into() -> None:
    from uav_rl.env.maps import MovingObstacle

    # A 15 m patrol crossing x = 150 at 5 m/s, on the UAV's line y = 0 at t = 10 s: when a straight flight at
    # 15 m/s gets there.
    patrol = MovingObstacle(radius=15.0, speed=5.0, waypoints=((150.0, -100.0), (150.0, 100.0)), offset=50.0)
    static = MapSpec(goal=(300.0, 0.0), name="line")
    moving = MapSpec(goal=(300.0, 0.0), moving=(patrol,), name="patrol")
    blind = plan(static, initial_heading=0.0)
    assert blind.success and replay(moving, 0.0, blind.yaw_rates)["collision"]
    aware = plan(moving, initial_heading=0.0)
    assert aware.success
    outcome = replay(moving, 0.0, aware.yaw_rates)
    assert outcome["success"] and not outcome["collision"]
    assert aware.path_length >= blind.path_length and aware.yaw_rates != blind.yaw_rates  # it swerves


def test_space_time_plans_on_the_moving_paper_maps_are_accepted_by_the_env() -> None:
    for name in ("mixed_moving", "dense_moving"):
        spec = load_map(name)
        assert isinstance(spec, MapSpec)
        for heading in (0.0, 2.0):
            result = plan(spec, initial_heading=heading)
            assert result.success, (name, heading)
            assert replay(spec, heading, result.yaw_rates)["success"], (name, heading)


def test_the_planner_takes_the_env_config_of_a_checkpoint_with_the_cue_patch() -> None:
    """A benchmark plans with the checkpoint's env config: a geodesic patch (sensor_geodesic only) is no error."""
    config = EnvConfig(observation="sensor_geodesic", geodesic={"patch": 5}, curriculum={"enabled": True})
    assert plan(load_map("simple"), initial_heading=0.0, env_config=config).success
