"""Sensed maps (issue #33): the mapping lidar, the known-occupancy grid, the known map's fields, and ``prior=1``."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from tests.helpers import Constant
from uav_rl.benchmark import markdown_report
from uav_rl.env import UAVEnv, sensing
from uav_rl.env.config import EnvConfig, GeodesicConfig, SensingConfig
from uav_rl.env.fields import geodesic_field
from uav_rl.env.known_map import planning_world
from uav_rl.env.layouts import world_of
from uav_rl.env.maps import MapSpec
from uav_rl.evaluation import run_episodes
from uav_rl.plotting import plot_known_map
from uav_rl.references import replanning_rival

BOUNDS = ((-100.0, 400.0), (-100.0, 400.0))
# A wall one 10 m cell thick, on the lattice of a 10 m grid from (-100, -100): cells i = 15, j = 5 ... 14.
WALL = (50.0, -50.0, 60.0, 50.0)
BEHIND = (100.0, 0.0, 10.0)  # a circle the wall hides from the start


def _spec(**changes: object) -> MapSpec:
    fields = {"name": "wall", "start": (0.0, 0.0), "goal": (300.0, 0.0), "goal_radius": 10.0, "bounds": BOUNDS,
              "circles": (BEHIND,), "rectangles": (WALL,)}
    return MapSpec(**{**fields, **changes})  # type: ignore[arg-type]


def _scan(position: tuple[float, float], *, rays: int = 64, heading: float = 0.0) -> sensing.Scan:
    world = world_of(_spec())
    known = torch.zeros(1, sensing.obstacle_slots(world), dtype=torch.bool)
    return sensing.scan(torch.tensor([position]), torch.tensor([[heading]]), world, known,
                        SensingConfig(rays=rays))


def test_an_obstacle_behind_a_wall_is_unknown_until_a_beam_reaches_it() -> None:
    # Slots: circle 0 (behind the wall), rectangle 1 (the wall).
    from_start = _scan((0.0, 0.0), rays=360)
    assert from_start.seen.tolist() == [[False, True]]
    past_the_wall = _scan((80.0, 60.0), rays=360)  # above the wall's end: the circle is in sight, 60 m away
    assert past_the_wall.seen[0, 0]


def test_a_beam_that_hits_marks_the_cell_it_ends_in_and_only_that_one() -> None:
    world = world_of(_spec())
    grid = sensing.known_grid(world.bounds, 10.0)
    assert grid.shape == (50, 50)
    heading = torch.tensor([[0.0]])
    found = _scan((0.0, 5.0), rays=1)  # one beam along +x, ending on the wall's face x = 50 at y = 5
    assert found.ends[0, 0].tolist() == pytest.approx([50.0, 5.0])
    cells, newly = sensing.mark(torch.zeros(1, *grid.shape, dtype=torch.bool), found, heading, grid, rays=1)
    # (50 + 100) / 10 = 15 (the cell beyond the face), (5 + 100) / 10 = 10.5 -> 10.
    assert cells.sum() == 1 and cells[0, 15, 10]
    assert newly.tolist() == [[True]]
    again, newly = sensing.mark(cells, found, heading, grid, rays=1)
    assert torch.equal(again, cells) and newly.tolist() == [[False]]


def test_a_beam_on_a_known_obstacle_or_into_the_open_marks_nothing() -> None:
    world = world_of(_spec())
    heading = torch.tensor([[0.0]])
    known = torch.tensor([[False, True]])  # the wall known a priori
    found = sensing.scan(torch.tensor([[0.0, 5.0]]), heading, world, known, SensingConfig(rays=1))
    assert found.marks.tolist() == [[False]] and found.seen[0, 1]
    open_air = sensing.scan(torch.tensor([[0.0, 5.0]]), torch.tensor([[3.14159]]), world, known, SensingConfig(rays=1))
    assert open_air.marks.tolist() == [[False]] and not open_air.seen.any()
    assert float(open_air.ends[0, 0, 0]) == pytest.approx(-150.0, abs=1e-3)  # the beam's reach: no bound ends it


def test_runs_of_marked_cells_become_boxes_and_one_cell_gaps_close() -> None:
    grid = sensing.KnownGrid(torch.tensor([[0.0, 0.0]]), 10.0, (4, 5))
    cells = torch.zeros(1, 4, 5, dtype=torch.bool)
    cells[0, 1, 0] = cells[0, 1, 2] = cells[0, 1, 3] = True  # column 1: a dot, a gap, a run of two
    boxes = sensing.cell_boxes(cells, grid)
    assert boxes[0].tolist() == [[10.0, 0.0, 20.0, 10.0], [10.0, 20.0, 20.0, 40.0]]
    closed = sensing.close_gaps(cells)
    assert closed[0, 1].tolist() == [True, True, True, True, False]  # the gap between two marks, nothing else
    assert closed.sum() == 4
    assert sensing.cell_boxes(torch.zeros(2, 4, 5, dtype=torch.bool), grid).shape == (2, 0, 4)


def test_a_planner_reads_only_the_known_boxes_within_its_reach() -> None:
    boxes = torch.tensor([[[10.0, 0.0, 20.0, 10.0], [100.0, 0.0, 110.0, 10.0], [0.0, 0.0, 0.0, 0.0],
                           [0.0, 40.0, 10.0, 50.0]],
                          [[100.0, 0.0, 110.0, 10.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0],
                           [0.0, 0.0, 0.0, 0.0]]])
    position = torch.tensor([[0.0, 5.0], [0.0, 0.0]])
    # env 0: the box 10 m away and the one 35 m away (not the one 100 m away, nor padding); env 1: none in 50 m
    near = sensing.near_boxes(boxes, position, 50.0)
    assert near.tolist() == [[[10.0, 0.0, 20.0, 10.0], [0.0, 40.0, 10.0, 50.0]], [[0.0, 0.0, 0.0, 0.0]] * 2]
    assert sensing.near_boxes(boxes, position, 20.0).tolist() == [[[10.0, 0.0, 20.0, 10.0]], [[0.0, 0.0, 0.0, 0.0]]]
    assert sensing.near_boxes(boxes, position, 1.0).shape == (2, 0, 4)


def test_the_shield_decides_the_same_with_the_cells_out_of_its_reach_left_out() -> None:
    from uav_rl.planners.shield import Lookahead, rollouts

    env = _sensed_env(_spec(start=(20.0, 0.0)))
    td = env.reset()
    cells = td.get("known_cells").clone()
    cells[0, 40, 5:15] = cells[0, 10:30, 30] = True  # known far off: a wall at x = 300 m, one along y = 200 m
    td.set("known_cells", cells)
    shield = Lookahead(env.config)
    params, rates, fan = shield.constants(torch.device("cpu"))
    position, heading = td.get("position"), td.get("heading")
    start = td.get("step_count").float() * env.config.dt
    whole, near = planning_world(td, env.config), planning_world(td, env.config, decisions=shield.horizon)
    assert near.rectangles.shape[1] < whole.rectangles.shape[1]  # cells beyond 60 m were known and left out
    candidates = fan.expand(1, -1)
    a = rollouts(position, heading, start, whole, candidates, rates, shield.horizon, params)
    b = rollouts(position, heading, start, near, candidates, rates, shield.horizon, params)
    assert torch.equal(a.safe, b.safe) and not bool(a.safe.all())  # the wall ahead rules some rates out


def _sensed_env(spec: MapSpec, **params: object) -> UAVEnv:
    fields = {"observation": "sensor_geodesic", "map_knowledge": "sensed", "initial_heading": 0.0,
              "geodesic": {"resolution": 10.0, "inflation": 0.0}, "sensing": {"rays": 720}}
    return UAVEnv(spec, 1, seed=0, **{**fields, **params})  # type: ignore[arg-type]


def test_the_field_of_a_known_map_with_one_discovered_wall_equals_the_field_of_a_map_holding_just_that_wall() -> None:
    # From 20 m before the wall, 720 beams find every cell of its face: the known map is the wall, cell for cell.
    env = _sensed_env(_spec(start=(20.0, 0.0), circles=()))
    env.reset()
    wall_only = world_of(_spec(circles=()))
    source = env.layout_source
    expected = geodesic_field(wall_only.circles, wall_only.rectangles, wall_only.goal, wall_only.goal_radius,
                              source.bounds, env.config.geodesic, window=source.field_window(wall_only.goal))
    assert env.known_map is not None and env.known_map.field is not None
    assert torch.equal(env.known_map.field.distance, expected.distance)
    free = geodesic_field(wall_only.circles, wall_only.rectangles[:, :0], wall_only.goal, wall_only.goal_radius,
                          source.bounds, env.config.geodesic, window=source.field_window(wall_only.goal))
    assert not torch.equal(free.distance, expected.distance)  # (the wall does change the field)


def test_a_new_cell_on_the_way_marches_the_field_again_and_one_off_it_does_not() -> None:
    # The wall is beyond the lidar's reach at the start (100 m reach, wall 150 m ahead): the first field is free space.
    spec = _spec(start=(-100.0 + 5.0, 0.0), circles=(), rectangles=(WALL,))
    env = _sensed_env(spec, sensing={"rays": 720, "range": 100.0})
    td = env.reset()
    assert not td["known_cells"].any()
    assert env.known_map is not None and env.known_map.field is not None
    before = env.known_map.field.distance.clone()
    td["action"] = torch.zeros(1, 1)
    for _ in range(5):  # straight on at 15 m/s: the wall's face comes within 100 m after the third decision
        td = env.step(td)["next"].clone()
        td["action"] = torch.zeros(1, 1)
    assert td["known_cells"].any()
    assert not torch.equal(env.known_map.field.distance, before)  # the wall blocks the straight way: marched again
    assert td["field_age"].item() < 5
    # A wall beside the way (far off the start-goal line, seen but on no near-shortest way): never marched for it.
    aside = _sensed_env(_spec(start=(-95.0, 0.0), circles=(), rectangles=((0.0, 60.0, 10.0, 160.0),)),
                        sensing={"rays": 720, "range": 100.0})
    td = aside.reset()
    assert aside.known_map is not None and aside.known_map.field is not None
    first = aside.known_map.field.distance.clone()
    for _ in range(5):
        td["action"] = torch.zeros(1, 1)
        td = aside.step(td)["next"].clone()
    assert td["known_cells"].any() and td["field_age"].item() == 5
    assert torch.equal(aside.known_map.field.distance, first)


def test_prior_one_flies_as_the_full_map_bit_for_bit() -> None:
    params = {"observation": "sensor_geodesic", "reward": {"shaping": "geodesic"}, "geodesic": {"patch": 5}}
    full = UAVEnv("dense", 4, seed=3, **params)  # type: ignore[arg-type]
    sensed = UAVEnv("dense", 4, seed=3, map_knowledge="sensed", sensing={"prior": 1.0}, **params)  # type: ignore[arg-type]
    assert sensed.known_map is None
    a, b = full.reset(), sensed.reset()
    rates = torch.Generator().manual_seed(0)
    for _ in range(30):
        action = torch.rand(4, 1, generator=rates) * 2 - 1
        a["action"], b["action"] = action, action.clone()
        a, b = full.step_and_maybe_reset(a)[1], sensed.step_and_maybe_reset(b)[1]
        for key in ("observation", "position", "heading", "step_count"):
            assert torch.equal(a[key], b[key]), key


def test_the_shield_plans_on_the_known_map() -> None:
    env = _sensed_env(_spec(start=(20.0, 0.0)))
    td = env.reset()
    planned = planning_world(td, env.config)
    # The circle behind the wall is unknown (padding in the planner's world); the wall's face is known as cells.
    assert planned.circles[0, 0, 2] == 0
    assert planned.rectangles.shape[1] > 1
    full = planning_world(td, EnvConfig(observation="sensor"))
    assert torch.equal(full.circles, env.layout_source.worlds(torch.tensor([0])).circles)


def test_the_prior_share_is_drawn_per_episode() -> None:
    world = world_of(_spec())
    draws = sensing.draw_prior(world, 4000, 0.5, torch.Generator().manual_seed(0))
    assert draws.shape == (4000, 2)
    assert 0.47 < draws.float().mean() < 0.53
    assert not sensing.draw_prior(world, 10, 0.0, torch.Generator().manual_seed(0)).any()
    # A share drawn per episode in [0, 1]: half the obstacles on average, and some episodes knowing none or all.
    spread = sensing.draw_prior(world, 4000, 0.0, torch.Generator().manual_seed(0), prior_max=1.0).float()
    assert 0.47 < spread.mean() < 0.53
    assert (spread.sum(-1) == 0).any() and (spread.sum(-1) == 2).any()


def test_the_share_discovered_counts_real_obstacles_known_or_seen() -> None:
    world = world_of(_spec())
    seen = torch.tensor([[False, True], [True, True], [False, False]])
    assert sensing.discovered_share(seen, world).squeeze(-1).tolist() == [0.5, 1.0, 0.0]


def test_resume_restores_the_known_fields() -> None:
    env = _sensed_env(_spec(start=(20.0, 0.0)))
    env.reset()
    state = env.state_dict()
    other = _sensed_env(_spec(start=(20.0, 0.0)))
    other.load_state_dict(state)
    assert other.known_map is not None and env.known_map is not None
    assert other.known_map.field is not None and env.known_map.field is not None
    assert torch.equal(other.known_map.field.distance, env.known_map.field.distance)


@pytest.mark.parametrize(("params", "field"), [
    ({"map_knowledge": "partial"}, "map_knowledge='partial'"),
    ({"map_knowledge": "sensed", "sensing": {"rays": 0}}, "sensing.rays=0"),
    ({"map_knowledge": "sensed", "sensing": {"range": 0.0}}, "sensing.range=0.0"),
    ({"map_knowledge": "sensed", "sensing": {"range": -5.0}}, "sensing.range=-5.0"),
    ({"map_knowledge": "sensed", "sensing": {"prior": 1.5}}, "sensing.prior=1.5"),
    ({"map_knowledge": "sensed", "sensing": {"prior": -0.1}}, "sensing.prior=-0.1"),
    ({"map_knowledge": "sensed", "sensing": {"refresh": 0}}, "sensing.refresh=0"),
    ({"map_knowledge": "sensed", "sensing": {"prior": 0.5, "prior_max": 0.2}}, "sensing.prior_max=0.2"),
    ({"map_knowledge": "sensed"}, "map_knowledge='sensed': needs observation="),  # the paper observation
])
def test_bad_values_are_refused_naming_the_field(params: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=field.replace("(", r"\(").replace(".", r"\.")):
        EnvConfig(**params)  # type: ignore[arg-type]


def test_the_geodesic_config_of_a_sensed_grid_defaults_to_the_fields_lattice() -> None:
    config = EnvConfig(observation="sensor", map_knowledge="sensed", geodesic=GeodesicConfig(resolution=7.5))
    assert config.sensing_resolution == 7.5
    assert EnvConfig(observation="sensor", map_knowledge="sensed", sensing={"resolution": 4.0}).sensing_resolution == 4.0  # type: ignore[arg-type]


def test_an_evaluation_reports_what_was_discovered_and_when_each_cell_became_known(tmp_path: Path) -> None:
    # Straight on at the wall from 195 m away with a 100 m lidar: nothing known at the first scan, the face by the end.
    spec = _spec(start=(-95.0, 0.0))
    env = _sensed_env(spec, sensing={"rays": 720, "range": 100.0})
    results = run_episodes(env, Constant(0.0))
    assert bool(results.collision[0])  # it flies into the wall it has come to know
    assert results.discovered is not None and float(results.discovered[0]) == 0.5  # the wall, not the circle behind
    assert results.metrics()["discovered"] == 0.5
    times = results.known_maps[0]
    assert times.dtype == torch.int16 and times.max() <= int(results.steps[0])
    assert (times == 0).sum() == 0 and (times > 0).any()  # nothing at the first scan; the face later
    known = times >= 0
    assert known[15, 5:15].all()  # the face's cells, x in [50, 60), y in [-50, 50)
    assert results.known_priors[0].tolist() == [False, False]  # prior 0: neither the circle nor the wall
    cells = sensing.KnownCells(known.numpy(), (-100.0, -100.0), 10.0, results.known_priors[0].numpy())
    plot_known_map(spec, cells, results.trajectories, successes=[False], path=tmp_path / "known.png")
    assert (tmp_path / "known.png").stat().st_size > 0


def test_the_obstacles_known_before_the_flight_are_kept_per_episode_and_drawn() -> None:
    env = _sensed_env(_spec(start=(-95.0, 0.0)), sensing={"prior": 1.0 - 1e-6, "range": 100.0})
    results = run_episodes(env, Constant(0.0))
    assert results.known_priors[0].tolist() == [True, True]  # (prior < 1 keeps the sensed machinery on)
    from matplotlib.patches import Circle, Rectangle

    figure = plot_known_map(_spec(start=(-95.0, 0.0)), sensing.KnownCells(
        results.known_maps[0].numpy() >= 0, (-100.0, -100.0), 10.0, results.known_priors[0].numpy()))
    known_ax = figure.axes[1]
    grey = [p for p in known_ax.patches if isinstance(p, (Circle, Rectangle)) and p.get_facecolor()[:3] == (0.35,) * 3]
    assert len(grey) == 2  # the circle and the wall, drawn as known before the flight


def test_the_replanning_rival_flies_from_the_policys_headings_and_the_table_shows_it() -> None:
    # The wall map with a 100 m lidar: the rival sees the wall late, replans round it and arrives.
    spec = _spec(start=(-95.0, 0.0), circles=())
    config = EnvConfig(observation="sensor", map_knowledge="sensed", initial_heading=0.0,
                       sensing=SensingConfig(rays=360, range=100.0), geodesic=GeodesicConfig(resolution=10.0))
    flown = run_episodes(_sensed_env(spec, sensing={"rays": 360, "range": 100.0}), Constant(0.0))
    flown.success[0] = True  # (as if the policy had arrived, at twice the straight distance)
    flown.path_length[0] = 2 * 395.0
    row = replanning_rival(spec, flown, config, episodes=4)
    assert row["replanner_episodes"] == 1 and row["replanner_success_rate"] == 1.0
    assert row["replan_time_mean_s"] is not None  # the wall made it search again
    assert 1.5 < row["path_ratio_replanner"] < 2.0  # the rival's way round is longer than the straight 395 m
    table = markdown_report({"checkpoints": [{"checkpoint": "x", "frames": 0, "maps": [
        {"map": "wall", "success_rate": 1.0, "path_ratio_lower_bound": 1.0, "path_ratio_planner": None, "spl": 1.0,
         "discovered": 0.5, "decision_time_ms": 2.0, **row}], "mean": {
        "success_rate": 1.0, "maps_at_97_5": 1, "maps": 1, "path_ratio_lower_bound": 1.0, "path_ratio_planner": None,
        "spl": 1.0, "discovered": 0.5, "decision_time_ms": 2.0, **row}}]})
    assert "discovered % · path/replanning A* · decision ms / replan ms" in table
    assert f"· 50.0 · {row['path_ratio_replanner']:.3f} · 2.0 / {1e3 * row['replan_time_mean_s']:.0f} |" in table
