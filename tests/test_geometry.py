"""Signed distances, swept segment tests and ray casts: hand-worked cases and brute-force properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_rl.env import geometry

COORD = st.floats(-100.0, 100.0, allow_nan=False, width=32)
SAMPLES = 2000
# float32 rounding of coordinates up to ~200 m is ~1e-5 m; this band covers it with room.
ROUNDING = 1e-3


def t(values) -> torch.Tensor:
    return torch.tensor(values, dtype=torch.float32)


# ------------------------------------------------------------------ signed distances


def test_circle_signed_distance_by_hand():
    circles = t([[0.0, 0.0, 2.0], [10.0, 0.0, 1.0]])
    points = t([[3.0, 4.0], [0.0, 1.0], [10.0, 0.0]])
    # |(3,4)| - 2 = 3 and |(3,4)-(10,0)| - 1 = sqrt(65) - 1; inside: 1 - 2 = -1; the centre: -r.
    expected = t([[3.0, math.sqrt(65) - 1], [-1.0, math.sqrt(101) - 1], [8.0, -1.0]])
    torch.testing.assert_close(geometry.circle_signed_distance(points, circles), expected)


def test_rectangle_signed_distance_by_hand():
    box = t([[0.0, 0.0, 2.0, 4.0]])
    points = t([[3.0, 1.0], [3.0, 6.0], [1.0, 1.0], [1.0, 3.5], [-1.0, 2.0], [2.0, 4.0]])
    # beside a face: 1; off the corner (2, 4): sqrt(1 + 4); inside: minus the distance to the nearest face.
    expected = t([[1.0], [math.sqrt(5)], [-1.0], [-0.5], [1.0], [0.0]])
    torch.testing.assert_close(geometry.rectangle_signed_distance(points, box), expected)


def test_obstacle_distance_takes_the_nearest_surface():
    circles = t([[[0.0, 20.0, 5.0]]])
    rectangles = t([[[10.0, -1.0, 12.0, 1.0]]])
    points = t([[[0.0, 0.0], [0.0, 16.0]]])
    # (0, 0): circle 15, box 10 -> 10; (0, 16): circle -1 (inside), box sqrt(100 + 225) -> -1.
    torch.testing.assert_close(geometry.obstacle_distance(points, circles, rectangles), t([[10.0, -1.0]]))


# ------------------------------------------------------------------ swept segments, by hand


def test_segment_touching_a_circle_tangentially_hits_and_just_above_misses():
    circle = t([[0.0, 0.0, 1.0]])
    assert geometry.segment_hits_circles(t([-5.0, 1.0]), t([5.0, 1.0]), circle).item()
    assert not geometry.segment_hits_circles(t([-5.0, 1.01]), t([5.0, 1.01]), circle).item()


def test_segment_stopping_short_of_a_circle_misses():
    circle = t([[20.0, 0.0, 4.0]])
    # the segment ends at x = 15, the disc starts at x = 16
    assert not geometry.segment_hits_circles(t([0.0, 0.0]), t([15.0, 0.0]), circle).item()
    assert geometry.segment_hits_circles(t([0.0, 0.0]), t([16.0, 0.0]), circle).item()


def test_thin_wall_between_the_two_ends_is_hit():
    wall = t([[7.0, -50.0, 8.0, 50.0]])  # 1 m thick, both ends (0 and 15) outside
    assert geometry.segment_hits_rectangles(t([0.0, 0.0]), t([15.0, 0.0]), wall).item()
    assert geometry.segment_hits_rectangles(t([15.0, 3.0]), t([0.0, -3.0]), wall).item()


@pytest.mark.parametrize(
    ("start", "end", "hits"),
    [
        ([0.0, 60.0], [15.0, 60.0], False),  # parallel to x, above the box
        ([7.5, -60.0], [7.5, -51.0], False),  # vertical (dx = 0), below the box
        ([7.5, -60.0], [7.5, -50.0], True),  # vertical, ends on the bottom face
        ([0.0, 50.0], [15.0, 50.0], True),  # runs along the top face
        ([7.5, 0.0], [7.5, 0.0], True),  # zero length, inside
        ([0.0, 0.0], [0.0, 0.0], False),  # zero length, outside
        ([0.0, -60.0], [20.0, -40.0], False),  # diagonal past the corner (8, -50): reaches x=8 at y=-52
    ],
)
def test_segment_vs_box_edge_cases(start, end, hits):
    wall = t([[7.0, -50.0, 8.0, 50.0]])
    assert geometry.segment_hits_rectangles(t(start), t(end), wall).item() is hits


def test_segment_point_distance_by_hand():
    centres = t([[5.0, 3.0], [-4.0, 3.0], [13.0, -6.0]])
    # foot of the perpendicular inside the segment: 3; before the start: |(-4, 3)| = 5; past the end (10, 0):
    # |(3, -6)|.
    expected = t([3.0, 5.0, math.hypot(3.0, 6.0)])
    torch.testing.assert_close(geometry.segment_point_distance(t([0.0, 0.0]), t([10.0, 0.0]), centres), expected)


# ------------------------------------------------------------------ swept segments, brute force


def _brute_force_min_distance(start, end, signed_distance):
    """Min of the signed distance over SAMPLES points of the segment, and the spacing of those points."""
    fractions = torch.linspace(0.0, 1.0, SAMPLES, dtype=torch.float64)[:, None]
    points = torch.tensor(start, dtype=torch.float64) * (1 - fractions) + torch.tensor(end, dtype=torch.float64) * fractions
    spacing = float(np.hypot(end[0] - start[0], end[1] - start[1])) / (SAMPLES - 1)
    return signed_distance(points).amin(dim=0), spacing


def _assert_agrees(hits, minimum, spacing):
    """The sampled minimum d_s bounds the true one d: d_s - spacing/2 <= d <= d_s (1-Lipschitz distance)."""
    must_hit = minimum < -ROUNDING
    must_miss = minimum - spacing / 2 > ROUNDING
    assert not (must_hit & ~hits).any(), f"missed contact: sampled min {minimum[must_hit & ~hits]}"
    assert not (must_miss & hits).any(), f"phantom contact: sampled min {minimum[must_miss & hits]}"


segments = st.tuples(COORD, COORD, COORD, COORD, st.sampled_from(["free", "vertical", "horizontal"]))


def _segment(draw):
    x0, y0, x1, y1, kind = draw
    if kind == "vertical":
        x1 = x0
    elif kind == "horizontal":
        y1 = y0
    return [x0, y0], [x1, y1]


@settings(max_examples=50, deadline=None)
@given(
    segment=segments,
    circles=st.lists(st.tuples(COORD, COORD, st.floats(0.5, 50.0, width=32)), min_size=1, max_size=6),
)
def test_segment_hits_circles_matches_fine_sampling(segment, circles):
    start, end = _segment(segment)
    discs = t(circles)
    hits = geometry.segment_hits_circles(t(start), t(end), discs)
    minimum, spacing = _brute_force_min_distance(start, end, lambda p: geometry.circle_signed_distance(p, discs.double()))
    _assert_agrees(hits, minimum, spacing)


@settings(max_examples=50, deadline=None)
@given(
    segment=segments,
    boxes=st.lists(
        st.tuples(COORD, COORD, st.floats(0.5, 60.0, width=32), st.floats(0.5, 60.0, width=32)), min_size=1, max_size=6
    ),
)
def test_segment_hits_rectangles_matches_fine_sampling(segment, boxes):
    start, end = _segment(segment)
    rectangles = t([[x, y, x + w, y + h] for x, y, w, h in boxes])
    hits = geometry.segment_hits_rectangles(t(start), t(end), rectangles)
    minimum, spacing = _brute_force_min_distance(
        start, end, lambda p: geometry.rectangle_signed_distance(p, rectangles.double())
    )
    _assert_agrees(hits, minimum, spacing)


# ------------------------------------------------------------------ ray casts

WIDE_BOUNDS = t([[-1000.0, -1000.0, 1000.0, 1000.0]])


def _cast(origin, angles_deg, circles, rectangles, bounds=WIDE_BOUNDS, max_range=150.0):
    angles = torch.tensor(angles_deg, dtype=torch.float32) * (math.pi / 180)
    directions = torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)[None]
    return geometry.ray_distances(t([origin]), directions, t([circles]), t([rectangles]), bounds, max_range)[0]


FAR_BOX = [1.0e6, 1.0e6, 1.0e6, 1.0e6]  # the env's padding
FAR_CIRCLE = [1.0e6, 1.0e6, 0.0]


def test_ray_distances_by_hand():
    circles = [[50.0, 0.0, 10.0], FAR_CIRCLE]
    rectangles = [[-5.0, 30.0, 5.0, 40.0], FAR_BOX]
    bounds = t([[-300.0, -100.0, 800.0, 800.0]])
    # east: the circle's near side at 40; north: the box's bottom at 30; south: the bound y = -100 (100 m);
    # west: the bound x = -300 is beyond the 150 m reach -> 150; 45 deg: misses everything -> 150.
    distances = _cast([0.0, 0.0], [0.0, 90.0, 270.0, 180.0, 45.0], circles, rectangles, bounds)
    torch.testing.assert_close(distances, t([40.0, 30.0, 100.0, 150.0, 150.0]), atol=1e-4, rtol=0)


def test_ray_along_a_box_face_touches_it():
    # Due east from (0, 40) runs along the top face y = 40 of the box [20, 30] x [30, 40]: contact at x = 20,
    # the same as along the bottom face y = 30.
    box = [[20.0, 30.0, 30.0, 40.0]]
    torch.testing.assert_close(_cast([0.0, 40.0], [0.0], [FAR_CIRCLE], box), t([20.0]))
    torch.testing.assert_close(_cast([0.0, 30.0], [0.0], [FAR_CIRCLE], box), t([20.0]))


def test_ray_from_inside_an_obstacle_is_zero():
    distances = _cast([50.0, 1.0], [0.0, 123.0], [[50.0, 0.0, 10.0]], [FAR_BOX])
    torch.testing.assert_close(distances, t([0.0, 0.0]))
    distances = _cast([0.5, 35.0], [0.0, 200.0], [FAR_CIRCLE], [[-5.0, 30.0, 5.0, 40.0]])
    torch.testing.assert_close(distances, t([0.0, 0.0]))


def test_ray_ignores_obstacles_behind_it():
    distances = _cast([0.0, 0.0], [180.0], [[50.0, 0.0, 10.0]], [[20.0, -5.0, 30.0, 5.0]])
    torch.testing.assert_close(distances, t([150.0]))


def _march(origin, direction, circles, rectangles, bounds, max_range, step):
    """Brute force in float64: signed clearance (obstacles and walls) at points every ``step`` m."""
    ts = torch.arange(0.0, max_range + step, step, dtype=torch.float64)
    points = torch.tensor(origin, dtype=torch.float64) + ts[:, None] * torch.tensor(direction, dtype=torch.float64)
    clearance = geometry.obstacle_distance(points, circles.double(), rectangles.double())
    x_lo, y_lo, x_hi, y_hi = bounds.double()[0]
    walls = torch.stack([points[:, 0] - x_lo, x_hi - points[:, 0], points[:, 1] - y_lo, y_hi - points[:, 1]]).amin(0)
    return ts, torch.minimum(clearance, walls)


@settings(max_examples=50, deadline=None)
@given(
    origin=st.tuples(COORD, COORD),
    angle=st.floats(0.0, 2 * math.pi),
    circles=st.lists(st.tuples(COORD, COORD, st.floats(1.0, 40.0, width=32)), min_size=1, max_size=5),
    boxes=st.lists(
        st.tuples(COORD, COORD, st.floats(1.0, 60.0, width=32), st.floats(1.0, 60.0, width=32)), min_size=1, max_size=4
    ),
)
def test_ray_distances_match_marching(origin, angle, circles, boxes):
    circle_t = t(circles)
    box_t = t([[x, y, x + w, y + h] for x, y, w, h in boxes])
    bounds = t([[-150.0, -150.0, 150.0, 150.0]])  # near enough that some rays end on a wall
    max_range, step = 150.0, 0.05
    direction = [math.cos(angle), math.sin(angle)]
    ts, clearance = _march(origin, direction, circle_t, box_t, bounds, max_range, step)
    got = geometry.ray_distances(t([origin]), t([[direction]]), circle_t[None], box_t[None], bounds, max_range).item()
    # Contact lies between the first sample within step/2 of a surface (minus a step) and the first sample
    # inside; none at all -> max_range. Grazing by less than ROUNDING may count either way (float32, and
    # direction components below 1e-12 are treated as parallel).
    near = (clearance <= step / 2 + ROUNDING).nonzero()
    touched = (clearance <= -ROUNDING).nonzero()
    lower = max(float(ts[near[0]]) - step, 0.0) if len(near) else max_range
    upper = float(ts[touched[0]]) if len(touched) else max_range
    assert lower - ROUNDING <= got <= min(upper, max_range) + ROUNDING
