"""The hybrid-A* pilot: plans flown through the env as a policy, open loop and replanned."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from uav_rl.env import EnvConfig, MapSpec, UAVEnv
from uav_rl.env.maps import MovingObstacle
from uav_rl.evaluation import run_episodes
from uav_rl.planners import plan
from uav_rl.planners.pilot import PlannerPilot

WALL = MapSpec(goal=(150.0, 0.0), circles=((75.0, 0.0, 30.0),), name="wall")
PATROL = MapSpec(goal=(200.0, 0.0), bounds=((-100.0, 400.0), (-200.0, 200.0)),
                 moving=(MovingObstacle(radius=10.0, speed=5.0, waypoints=((100.0, -35.0), (100.0, 80.0))),), name="patrol")


def fly(spec: MapSpec, heading: float, pilot_mode: str, episodes: int = 1) -> tuple[PlannerPilot, object]:
    env = UAVEnv(spec, episodes, seed=0, initial_heading=heading)
    pilot = PlannerPilot(env.layout, env.config, mode=pilot_mode)
    return pilot, run_episodes(env, pilot)


def test_open_loop_flies_the_plan_exactly() -> None:
    """The env and the search share the transition: the plan replayed is the plan's path, decision for decision."""
    reference = plan(WALL, initial_heading=math.pi / 2)
    pilot, results = fly(WALL, math.pi / 2, "open_loop")
    assert bool(results.success[0])
    assert torch.equal(results.trajectories[0], torch.as_tensor(reference.path, dtype=torch.float32))
    assert float(results.path_length[0]) == pytest.approx(reference.path_length)
    assert pilot.stats.summary()["searches"] == 1 and pilot.stats.summary()["replans"] == 0


def test_replanning_searches_every_decision_and_arrives() -> None:
    pilot, results = fly(WALL, math.pi / 2, "replan")
    assert bool(results.success[0])
    summary = pilot.stats.summary()
    assert summary["searches"] == int(results.steps[0])  # one search per decision flown
    assert summary["replans"] == summary["searches"] - 1 and summary["plan_failures"] == 0
    assert summary["plan_time_max_s"] >= summary["plan_time_mean_s"] > 0


def test_replanning_every_third_decision() -> None:
    env = UAVEnv(WALL, 1, seed=0, initial_heading=0.0)
    pilot = PlannerPilot(env.layout, env.config, mode="replan", every=3)
    results = run_episodes(env, pilot)
    assert bool(results.success[0])
    assert pilot.stats.summary()["searches"] == math.ceil(int(results.steps[0]) / 3)


def test_a_search_from_decision_k_sees_the_patrols_at_k_dt() -> None:
    """Planning from decision 3 is planning at t = 0 on the map whose patrol is 3 s further along its route."""
    crossing = MovingObstacle(radius=10.0, speed=5.0, waypoints=((100.0, -35.0), (100.0, 80.0)))
    later = MovingObstacle(radius=10.0, speed=5.0, waypoints=((100.0, -35.0), (100.0, 80.0)), offset=15.0)
    now = plan(dataclasses.replace(PATROL, moving=(crossing,)), initial_heading=0.0, start=(45.0, 0.0), start_step=3)
    shifted = plan(dataclasses.replace(PATROL, moving=(later,)), initial_heading=0.0, start=(45.0, 0.0))
    frozen = plan(dataclasses.replace(PATROL, moving=(crossing,)), initial_heading=0.0, start=(45.0, 0.0))
    assert now.success and shifted.success
    assert now.yaw_rates == shifted.yaw_rates and now.path_length == shifted.path_length
    assert frozen.yaw_rates != now.yaw_rates  # the clock matters on this map


def test_the_replanning_pilot_threads_a_crossing_patrol() -> None:
    for heading in (0.0, 1.0):
        _, results = fly(PATROL, heading, "replan")
        assert bool(results.success[0]) and not bool(results.collision[0]), heading


def test_a_batch_of_episodes_plans_each_env_once_open_loop() -> None:
    env = UAVEnv(WALL, 3, seed=4)  # random initial headings
    pilot = PlannerPilot(env.layout, env.config, mode="open_loop")
    results = run_episodes(env, pilot, episodes=5)
    assert results.success.all()
    assert pilot.stats.episodes == 6 and pilot.stats.summary()["searches"] == 6  # two batches of 3 envs


@pytest.mark.parametrize(("kwargs", "message"), [({"mode": "closed"}, "mode='closed'"), ({"every": 0}, "every=0")])
def test_bad_settings_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        PlannerPilot(lambda i: WALL, EnvConfig(), **kwargs)
