"""A UAV with a body (``env.uav_radius``): grown obstacles in every test, its clearance, and the flown path length.

Every case is worked by hand: the UAV flies one 15 m decision east from (0, 0) (omega = 0, so the chords lie on
the x axis from 0 to 15 m) past an obstacle whose nearest surface is 1.5 m or 2.5 m from that line; a body of
radius 2 hits the first and clears the second by 0.5 m.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import torch
from tensordict.nn import TensorDictModule

from tests.helpers import cli
from uav_rl.env import MapError, MapSpec, UAVEnv, geometry
from uav_rl.env.config import EnvConfig, GeodesicConfig
from uav_rl.env.fields import geodesic_field
from uav_rl.env.layouts import world_of
from uav_rl.env.maps import MovingObstacle, validate_map
from uav_rl.env.step import StepParams, UAVState, transition
from uav_rl.evaluation import markdown_metrics, run_episodes

OPEN = ((-300.0, 800.0), (-300.0, 800.0))
RADIUS = 2.0


def fly_east(spec: MapSpec, uav_radius: float):
    """One decision east from the start, with the static clearance measured."""
    params = StepParams.of(EnvConfig(uav_radius=uav_radius, observation="sensor"), clearance=True)
    uav = UAVState(torch.tensor([list(spec.start)]), torch.zeros(1, 1), torch.zeros(1, 1, dtype=torch.int64))
    return transition(uav, world_of(spec), torch.zeros(1, 1), params)


def east_map(**obstacles) -> MapSpec:
    return MapSpec(goal=(400.0, 0.0), bounds=OPEN, name="east", **obstacles)


# ------------------------------------------------------------------ hand-worked collisions


@pytest.mark.parametrize("gap, hit", [(1.5, True), (2.5, False)])
def test_a_circle_passed_mid_chord(gap: float, hit: bool) -> None:
    # Centre above x = 7.5, the middle of the first chord... of the step's 3.75 m chords the second and third meet
    # there: the nearest point is inside the step, not at its ends (a swept test, not an end-point one).
    spec = east_map(circles=((7.5, 10.0 + gap, 10.0),))
    point, body = fly_east(spec, 0.0), fly_east(spec, RADIUS)
    assert not point.collision.item()
    assert body.collision.item() is hit
    assert float(point.static_separation) == pytest.approx(gap, abs=1e-4)
    # The body's clearance; a hit reads 0 (no depth: inside a grown box every distance is 0).
    assert float(body.static_separation) == pytest.approx(max(gap - RADIUS, 0.0), abs=1e-4)


@pytest.mark.parametrize("gap, hit", [(1.5, True), (2.5, False)])
def test_a_box_face_above_the_path(gap: float, hit: bool) -> None:
    spec = east_map(rectangles=((5.0, gap, 10.0, 20.0),))
    body = fly_east(spec, RADIUS)
    assert body.collision.item() is hit
    assert float(body.static_separation) == pytest.approx(max(gap - RADIUS, 0.0), abs=1e-4)


def test_a_box_corner_is_rounded_not_square() -> None:
    # The corner (15 + a, a) with a = 2.5 / sqrt(2) lies 2.5 m from the step's end (15, 0): a body of radius 2 clears
    # it by 0.5 m, though the box grown by 2 m as a square would hold (15, 0).
    a = 2.5 / math.sqrt(2)
    body = fly_east(east_map(rectangles=((15.0 + a, a, 40.0, 30.0),)), RADIUS)
    assert not body.collision.item()
    assert float(body.static_separation) == pytest.approx(0.5, abs=1e-4)
    closer = fly_east(east_map(rectangles=((15.0 + 1.5 / math.sqrt(2), 1.5 / math.sqrt(2), 40.0, 30.0),)), RADIUS)
    assert closer.collision.item()


@pytest.mark.parametrize("gap, hit", [(1.5, True), (2.5, False)])
def test_a_patrol_flying_beside(gap: float, hit: bool) -> None:
    # A patrol of radius 10 flying east at the UAV's speed, its centre 10 + gap north of it: the gap stays the same.
    patrol = MovingObstacle(radius=10.0, speed=15.0, waypoints=((0.0, 10.0 + gap), (300.0, 10.0 + gap)))
    spec = east_map(moving=(patrol,))
    point, body = fly_east(spec, 0.0), fly_east(spec, RADIUS)
    assert not point.collision.item()
    assert body.collision.item() is hit and body.moving_collision.item() is hit
    assert float(point.moving_separation) == pytest.approx(gap, abs=1e-3)
    assert float(body.moving_separation) == pytest.approx(gap - RADIUS, abs=1e-3)


@pytest.mark.parametrize("gap, out", [(1.5, True), (2.5, False)])
def test_the_bounds_are_met_by_the_body(gap: float, out: bool) -> None:
    spec = MapSpec(start=(0.0, 0.0), goal=(-100.0, -100.0), bounds=((-300.0, 15.0 + gap), (-300.0, 800.0)), name="b")
    assert fly_east(spec, RADIUS).out_of_bounds.item() is out
    assert not fly_east(spec, 0.0).out_of_bounds.item()


# ------------------------------------------------------------------ the growing itself


def test_grow_makes_the_rounded_box_and_keeps_padding() -> None:
    circles = torch.tensor([[[1.0, 2.0, 3.0], [1e6, 1e6, 0.0]]])
    boxes = torch.tensor([[[0.0, 0.0, 4.0, 2.0], [1e6, 1e6, 1e6, 1e6]]])
    bounds = torch.tensor([[-10.0, -10.0, 10.0, 10.0]])
    grown_c, grown_r, grown_b = geometry.grow(circles, boxes, bounds, 0.5)
    assert grown_c.tolist() == [[[1.0, 2.0, 3.5], [1e6, 1e6, 0.0],
                                 [0.0, 0.0, 0.5], [4.0, 0.0, 0.5], [4.0, 2.0, 0.5], [0.0, 2.0, 0.5],
                                 [1e6, 1e6, 0.0], [1e6, 1e6, 0.0], [1e6, 1e6, 0.0], [1e6, 1e6, 0.0]]]
    assert grown_r.tolist() == [[[-0.5, 0.0, 4.5, 2.0], [1e6, 1e6, 1e6, 1e6],
                                 [0.0, -0.5, 4.0, 2.5], [1e6, 1e6, 1e6, 1e6]]]
    assert grown_b.tolist() == [[-9.5, -9.5, 9.5, 9.5]]
    assert geometry.real_circles(grown_c).tolist() == [[True, False, True, True, True, True, False, False, False, False]]
    same = geometry.grow(circles, boxes, bounds, 0.0)
    assert all(a is b for a, b in zip(same, (circles, boxes, bounds), strict=True))


def test_segment_to_box_distance_by_hand() -> None:
    start, end = torch.tensor([0.0, 0.0]), torch.tensor([10.0, 0.0])
    boxes = torch.tensor([[12.0, 3.0, 20.0, 5.0], [4.0, 2.0, 6.0, 9.0], [-1.0, -1.0, 1.0, 1.0], [1e6, 1e6, 1e6, 1e6]])
    distance = geometry.segment_rectangle_distance(start, end, boxes)
    assert distance[:3].tolist() == pytest.approx([math.hypot(2.0, 3.0), 2.0, 0.0])
    assert distance[3].item() == math.inf  # padding


def test_the_grown_field_is_the_field_of_the_map_grown_by_hand() -> None:
    r = 3.0
    circles = torch.tensor([[[60.0, 40.0, 15.0]]])
    boxes = torch.tensor([[[100.0, -20.0, 130.0, 50.0]]])
    by_hand_circles = torch.tensor([[[60.0, 40.0, 18.0], [100.0, -20.0, r], [130.0, -20.0, r], [130.0, 50.0, r],
                                     [100.0, 50.0, r]]])
    by_hand_boxes = torch.tensor([[[97.0, -20.0, 133.0, 50.0], [100.0, -23.0, 130.0, 53.0]]])
    bounds = torch.tensor([[-50.0, -100.0, 250.0, 150.0]])
    goal, goal_radius = torch.tensor([[200.0, 10.0]]), torch.full((1, 1), 12.0)
    config = GeodesicConfig(resolution=2.0)
    grown = geodesic_field(circles, boxes, goal, goal_radius, bounds, config, uav_radius=r)
    by_hand = geodesic_field(by_hand_circles, by_hand_boxes, goal, goal_radius, bounds, config)
    point = geodesic_field(circles, boxes, goal, goal_radius, bounds, config)
    assert torch.equal(grown.distance, by_hand.distance)
    assert not torch.equal(grown.distance, point.distance)  # more cells blocked: the body is felt


# ------------------------------------------------------------------ validation


def test_bad_radii_are_refused_with_one_line_naming_the_field() -> None:
    for bad in (-1.0, math.nan, math.inf, True, "2"):
        with pytest.raises(ValueError) as info:
            EnvConfig(uav_radius=bad)
        assert str(info.value) == f"uav_radius={bad!r}: must be a finite number >= 0"


def test_a_bad_radius_on_the_command_line_is_one_line(tmp_path: Path) -> None:
    result = cli("uav_rl.plan", "env=simple", "env.initial_heading=0.785", "env.uav_radius=-1",
                 f"hydra.run.dir={tmp_path / 'run'}")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == ["error: uav_radius=-1.0: must be a finite number >= 0"]
    flown = cli("uav_rl.fly", "map=simple", "env.uav_radius=nan", f"hydra.run.dir={tmp_path / 'fly'}")
    assert flown.returncode == 2
    assert flown.stderr.strip().splitlines() == ["error: env.uav_radius=nan: must be a finite number >= 0 (or null)"]


def test_a_start_within_the_radius_of_an_obstacle_is_refused() -> None:
    spec = MapSpec(goal=(200.0, 200.0), circles=((100.0, 100.0, 5.0), (0.0, 3.5, 2.0)), name="close")
    validate_map(spec)  # a point fits: 1.5 m from the circle's surface
    with pytest.raises(MapError, match=r"^map.start=\[0.0, 0.0\]: lies within uav_radius=2 m of circles\[1\]$"):
        validate_map(spec, uav_radius=2.0)
    with pytest.raises(MapError, match=r"lies within uav_radius=2 m of circles\[1\]"):
        UAVEnv(spec, 1, uav_radius=2.0)
    boxed = MapSpec(goal=(200.0, 200.0), rectangles=((190.0, 201.0, 210.0, 220.0),), name="boxed")
    with pytest.raises(MapError, match=r"^map.goal=\[200.0, 200.0\]: lies within uav_radius=2 m of rectangles\[0\]$"):
        validate_map(boxed, uav_radius=2.0)


def test_a_gap_narrower_than_the_body_is_unreachable() -> None:
    # A wall across the map from bound to bound at x = 100..110, open only at y in (200, 203): 3 m wide.
    wall = MapSpec(goal=(250.0, 250.0), rectangles=((100.0, -300.0, 110.0, 200.0), (100.0, 203.0, 110.0, 800.0)),
                   name="wall")
    validate_map(wall)  # a point passes
    validate_map(wall, uav_radius=1.4)  # 2.8 m of body fits through 3 m
    with pytest.raises(MapError, match=r"cannot be reached from the start .* by a body of uav_radius=1.6 m"):
        validate_map(wall, uav_radius=1.6)


# ------------------------------------------------------------------ what the evaluators report


def test_a_straight_flight_past_a_circle_reports_its_clearance_and_the_flown_length() -> None:
    # East along y = 0 from (0, 0) to the goal (300, 0) of radius 12, past a circle of radius 10 centred 20 m north:
    # the body's clearance is 20 - 10 - 2 = 8 m; the goal circle is entered at x = 288 during the 20th decision
    # (285 -> 300), so 288 m are flown and 20 decisions = 300 m counted.
    spec = MapSpec(goal=(300.0, 0.0), goal_radius=12.0, bounds=OPEN, circles=((150.0, 20.0, 10.0),), name="past")
    env = UAVEnv(spec, 3, seed=0, initial_heading=0.0, uav_radius=RADIUS, observation="sensor", clearance=True)
    straight = TensorDictModule(lambda obs: torch.zeros(obs.shape[0], 1), in_keys=["observation"], out_keys=["action"])
    metrics = run_episodes(env, straight).metrics()
    assert metrics["success_rate"] == 1.0
    assert metrics["path_length"] == pytest.approx(288.0, abs=1e-3)
    assert metrics["decision_path_length"] == 300.0
    for stat in ("mean", "p5", "min"):
        assert metrics[f"static_clearance_{stat}"] == pytest.approx(8.0, abs=1e-4)
        assert metrics[f"patrol_clearance_{stat}"] is None  # no patrol on the map
    table = markdown_metrics({**metrics, "algo": "straight", "env": "past"})
    assert "clearance per episode (m): static obstacles 8.00 / 8.00 / 8.00" in table
    assert "| 288.00 ± 0.00 |" in table
