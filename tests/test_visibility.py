"""The visibility-graph lower bound: exact where the answer is known, never above a flyable path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_rl.env import BUILTIN_MAPS, MapSpec
from uav_rl.planners import plan, visibility_lower_bound

R = 12.0  # goal radius of every map here


def around_circle(start: np.ndarray, goal: np.ndarray, centre: np.ndarray, r: float) -> float:
    """Shortest path between two points around one disc: tangent, arc, tangent."""
    d1, d2 = np.linalg.norm(start - centre), np.linalg.norm(goal - centre)
    t1, t2 = math.sqrt(d1**2 - r**2), math.sqrt(d2**2 - r**2)
    between = math.acos(np.dot(start - centre, goal - centre) / (d1 * d2))
    arc = between - math.acos(r / d1) - math.acos(r / d2)
    return t1 + t2 + r * arc


def test_open_field_is_the_straight_line_to_the_goal_edge() -> None:
    spec = MapSpec(goal=(300.0, 400.0))
    bound = visibility_lower_bound(spec)
    assert bound.length == pytest.approx(500.0 - R)
    np.testing.assert_allclose(bound.path, [[0, 0], [300, 400]])


@pytest.mark.parametrize("offset", [0.0, 10.0, -25.0])
def test_one_circle_matches_tangent_arc_tangent_from_below(offset: float) -> None:
    spec = MapSpec(goal=(300.0, 0.0), circles=((150.0, offset, 60.0),))
    exact = around_circle(np.array([0.0, 0.0]), np.array([300.0, 0.0]), np.array([150.0, offset]), 60.0)
    bounds = [visibility_lower_bound(spec, polygon_sides=n).length + R for n in (8, 16, 64)]
    assert bounds[0] <= bounds[1] <= bounds[2] <= exact + 1e-6  # more sides: tighter here, never above
    assert bounds[2] >= 0.995 * exact


def test_box_is_passed_over_its_corners() -> None:
    spec = MapSpec(goal=(100.0, 0.0), rectangles=((40.0, -20.0, 60.0, 20.0),))
    bound = visibility_lower_bound(spec)
    assert bound.length == pytest.approx(2 * math.hypot(40, 20) + 20 - R)
    assert len(bound.path) == 4  # start, two corners along the top (or bottom) face, goal


def test_enclosed_goal_has_no_finite_bound() -> None:
    boxed = MapSpec(goal=(150.0, 0.0), rectangles=((120, -40, 125, 40), (175, -40, 180, 40), (120, 35, 180, 40),
                                                    (120, -40, 180, -35)))
    assert visibility_lower_bound(boxed).length == math.inf


def test_obstacle_over_the_goal_circle_is_relaxed_away() -> None:
    spec = MapSpec(goal=(200.0, 0.0), circles=((190.0, 0.0, 5.0),))  # on the straight line, overlapping the goal circle
    assert visibility_lower_bound(spec).length == pytest.approx(200.0 - R)


def test_polygon_sides_are_validated() -> None:
    with pytest.raises(ValueError, match="polygon_sides=2"):
        visibility_lower_bound(BUILTIN_MAPS["simple"], polygon_sides=2)


@pytest.mark.parametrize("name", ["simple", "mixed", "dense"])
def test_bound_lies_between_the_straight_line_and_hybrid_astar(name: str) -> None:
    spec = BUILTIN_MAPS[name]
    bound = visibility_lower_bound(spec).length
    straight = math.dist(spec.start, spec.goal) - spec.goal_radius
    planned = plan(spec, initial_heading=math.atan2(spec.goal[1] - spec.start[1], spec.goal[0] - spec.start[0]))
    assert planned.success
    assert straight <= bound <= planned.path_length
