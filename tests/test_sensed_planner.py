"""The replanning hybrid A* of sensed maps (issue #33): it plans on what it has seen, and replans when a wall it
could not see blocks its plan."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.helpers import cli
from uav_rl import plan as plan_app
from uav_rl.config import PlanConfig
from uav_rl.config.train import TrainEnvConfig
from uav_rl.env import EnvConfig, MapSpec, UAVEnv, sensing
from uav_rl.env.known_map import world_rows
from uav_rl.env.layouts import world_of
from uav_rl.env.world import World
from uav_rl.evaluation import run_episodes
from uav_rl.planners import PlannerConfig, PlannerPilot, plan
from uav_rl.planners.hybrid_astar import search_params
from uav_rl.planners.known_world import first_blocked, free_around, merged_runs, search_world

# A wall across the straight line, its near face 90 m from the start: beyond a 60 m lidar's reach at the start, within
# it from x = 31 m (the third decision ends at x = 45 m). The grid (10 m, from x = -50, y = -150) has the wall in
# column 14 (x 90-100), rows 12-17 (y -30-30).
WALL = MapSpec(start=(0.0, 0.0), goal=(150.0, 0.0), bounds=((-50.0, 250.0), (-150.0, 150.0)),
               rectangles=((90.0, -30.0, 100.0, 30.0),), name="far_wall")
SHORT_LIDAR = {"range": 60.0}


def sensed_env(knowledge: str = "sensed") -> UAVEnv:
    return UAVEnv(WALL, 1, seed=0, initial_heading=0.0, observation="sensor", map_knowledge=knowledge,
                  sensing=SHORT_LIDAR)


def known_world_at_reset(env: UAVEnv) -> World:
    td = env.reset()
    world = world_rows(World.from_tensordict(td["world"]), torch.tensor([0]))
    grid = sensing.known_grid(world.bounds, env.config.sensing_resolution)
    return search_world(world, td["known_obstacles"][0], td["known_cells"][0], grid, position=td["position"][0],
                        uav_radius=env.config.uav_radius)


def test_the_first_plan_flies_straight_through_the_unseen_wall() -> None:
    env = sensed_env()
    known = known_world_at_reset(env)
    assert not bool((known.rectangles[..., 0] < known.rectangles[..., 2]).any())  # nothing seen, nothing known
    first = plan(WALL, initial_heading=0.0, env_config=env.config, world=known)
    assert first.success and all(rate == 0.0 for rate in first.yaw_rates)
    assert first.path_length == pytest.approx(150 - 12, abs=1e-3)  # straight to the goal circle's edge


def test_the_search_replans_when_the_wall_becomes_known_and_reaches_the_goal() -> None:
    env = sensed_env()
    pilot = PlannerPilot(env.layout, env.config, mode="sensed")
    results = run_episodes(env, pilot)
    assert bool(results.success[0]) and not bool(results.collision[0])
    summary = pilot.stats.summary()
    assert summary["replans"] >= 1 and summary["plan_failures"] == 0
    assert summary["replan_time_max_s"] >= summary["replan_time_mean_s"] > 0
    path = results.trajectories[0]
    assert torch.equal(path[:4, 1], torch.zeros(4))  # straight while the wall was unseen (x = 0, 15, 30, 45)
    assert float(path[:, 1].abs().max()) > 30.0  # then around it
    # What it learned is the wall: every mark lies in the wall's column of cells.
    _, cells = pilot.last_known[0]  # type: ignore[misc]
    marked = cells.nonzero().tolist()
    assert marked and all(i == 14 and 12 <= j <= 17 for i, j in marked)


def test_with_the_whole_map_known_the_same_pilot_never_replans() -> None:
    full = sensed_env("full")
    pilot = PlannerPilot(full.layout, full.config, mode="sensed")
    results = run_episodes(full, pilot)
    summary = pilot.stats.summary()
    assert bool(results.success[0]) and summary["searches"] == 1 and summary["replans"] == 0
    sensed = sensed_env()
    replanned = run_episodes(sensed, PlannerPilot(sensed.layout, sensed.config, mode="sensed"))
    assert float(results.path_length[0]) < float(replanned.path_length[0])  # knowing costs less detour


def test_runs_of_marked_cells_merge_into_boxes() -> None:
    cells = np.zeros((5, 4), dtype=bool)
    cells[1:4, 2] = True  # a row of three cells along x: one box
    cells[0, 0:2] = True  # a column of two along y
    cells[4, 0:2] = True  # the same run two columns further: not neighbours, its own box
    boxes = sorted(merged_runs(cells))
    assert boxes == [(0, 0, 0, 1), (1, 2, 3, 2), (4, 0, 4, 1)]


def test_the_cells_around_the_uav_are_freed() -> None:
    grid = sensing.KnownGrid(torch.tensor([[0.0, 0.0]]), 10.0, (3, 3))
    cells = torch.ones(3, 3, dtype=torch.bool)
    # At (15, 15) the point UAV is in the centre cell only; a body of 6 m reaches the four cells beside it (5 m
    # away), not the corner cells (5 * sqrt(2) = 7.1 m away).
    point = free_around(cells, grid, torch.tensor([15.0, 15.0]), 0.0)
    assert point.sum() == 8 and not point[1, 1]
    body = free_around(cells, grid, torch.tensor([15.0, 15.0]), 6.0)
    assert body.tolist() == [[True, False, True], [False, False, False], [True, False, True]]


def test_a_plan_is_blocked_from_the_first_decision_that_meets_the_known_map() -> None:
    config = EnvConfig()
    straight = plan(MapSpec(goal=(150.0, 0.0), name="open"), initial_heading=0.0, env_config=config)
    assert len(straight.yaw_rates) == 10  # decision k flies x from 15 k to 15 (k + 1)
    open_world = world_of(MapSpec(goal=(150.0, 0.0), name="open"))
    params = search_params(config)
    assert first_blocked(straight, 0, 0, open_world, params) is None
    wall = open_world._replace(rectangles=torch.tensor([[[50.0, -5.0, 52.0, 5.0]]]))  # crossed by decision 3
    assert first_blocked(straight, 0, 0, wall, params) == 3
    assert first_blocked(straight, 3, 0, wall, params) == 3
    assert first_blocked(straight, 4, 0, wall, params) is None  # behind the UAV: no longer in the way


def test_the_plan_app_flies_the_replanning_search(tmp_path: Path) -> None:
    env = TrainEnvConfig(map="far_wall", observation="sensor", initial_heading=0.0, map_knowledge="sensed",
                         sensing=dict(SHORT_LIDAR))  # type: ignore[arg-type]
    report = plan_app.run(PlanConfig(env=env), tmp_path, WALL)
    saved = json.loads((tmp_path / "plan.json").read_text())
    assert saved["success"] and saved["replans"] >= 1 and saved["map_knowledge"] == "sensed"
    assert saved["replan_time_max_s"] >= saved["replan_time_mean_s"] > 0
    assert saved["path_length"] == pytest.approx(report["path_length"]) and saved["path"][0] == [0.0, 0.0]
    assert math.hypot(*(np.asarray(saved["path"][-1]) - WALL.goal)) <= 12 + 15  # ends in the goal's last decision
    assert (tmp_path / "plan.png").stat().st_size > 0


@pytest.mark.parametrize(("changes", "message"), [
    ({"map_knowledge": "partial"}, "map_knowledge='partial': must be one of ('full', 'sensed')"),
    ({"sensing": {"rays": 0}}, "sensing.rays=0: must be an integer >= 1"),
    ({"sensing": {"range": 0.0}}, "sensing.range=0.0: must be a finite number > 0"),
])
def test_the_plan_apps_bad_sensing_values_are_refused_naming_the_field(changes: dict, message: str) -> None:
    with pytest.raises(ValueError) as refused:
        PlanConfig(env=TrainEnvConfig(map="far_wall", observation="sensor", initial_heading=0.0, **changes))
    assert str(refused.value) == message


def test_bad_planner_margins_are_refused() -> None:
    for margin in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match=r"^planner.sensed_margin=.*: must be a finite number of metres >= 0$"):
            PlannerConfig(sensed_margin=margin)


@pytest.mark.slow
def test_the_plan_app_refuses_a_bad_margin_in_one_line(tmp_path: Path) -> None:
    done = cli("uav_rl.plan", "env=simple", "env.initial_heading=0", "env.map_knowledge=sensed",
               "planner.sensed_margin=-1", f"hydra.run.dir={tmp_path / 'r'}")
    assert done.returncode == 2
    assert done.stderr.strip() == "error: planner.sensed_margin=-1.0: must be a finite number of metres >= 0"
