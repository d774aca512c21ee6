"""Whether a layout can be flown: ranges, start and goal placement, patrols, and a reachable goal."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uav_rl.env.maps.limits import MAX_COORDINATE, MAX_OBSTACLES, MAX_PATROLS, MAX_WAYPOINTS
from uav_rl.env.maps.reachability import unreachable_reason
from uav_rl.env.maps.spec import MOVING_MODES, MapError, MapSpec, MovingObstacle


def check_counts(circles: int, rectangles: int, moving: int) -> None:
    """Raise :class:`MapError` for more obstacles than :mod:`uav_rl.env.maps.limits` allows."""
    if circles + rectangles > MAX_OBSTACLES:
        raise MapError(f"map: {circles} circles + {rectangles} rectangles = {circles + rectangles} static obstacles: "
                       f"at most {MAX_OBSTACLES} (env.maps.limits.MAX_OBSTACLES)")
    if moving > MAX_PATROLS:
        raise MapError(f"map: {moving} moving obstacles: at most {MAX_PATROLS} (env.maps.limits.MAX_PATROLS)")


def _check_extent(spec: MapSpec) -> None:
    """Every coordinate and size a finite number within :data:`MAX_COORDINATE` m: beyond, the env's float32
    arithmetic would misjudge collisions (and far beyond, overflow)."""
    entries: list[tuple[str, tuple[Any, ...]]] = [
        ("start", spec.start), ("goal", spec.goal), ("goal_radius", (spec.goal_radius,)),
        ("bounds", (*spec.bounds[0], *spec.bounds[1])),
        *((f"circles[{i}]", c) for i, c in enumerate(spec.circles)),
        *((f"rectangles[{i}]", r) for i, r in enumerate(spec.rectangles)),
        *((f"moving[{i}].waypoints[{j}]", w) for i, m in enumerate(spec.moving) for j, w in enumerate(m.waypoints)),
        *((f"moving[{i}].radius", (m.radius,)) for i, m in enumerate(spec.moving)),
    ]
    for label, values in entries:
        for value in values:
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not number or not math.isfinite(value):
                raise MapError(f"map.{label}={list(values)}: must hold finite numbers")
            if abs(value) > MAX_COORDINATE:
                raise MapError(f"map.{label}={list(values)}: coordinates and sizes must lie within "
                               f"{MAX_COORDINATE:,.0f} m of the origin (env.maps.limits.MAX_COORDINATE: the env computes "
                               "in float32); shift the map towards the origin")


def validate_map(spec: MapSpec, *, uav_radius: float = 0.0) -> None:
    """Raise :class:`MapError` for a layout that cannot be flown, by a point or, with ``uav_radius`` m, by a body:
    its start and goal then keep more than the radius from every obstacle and bound, no patrol covers the body
    at the start at t = 0, and the goal is reachable among the grown obstacles (:func:`grown_map`)."""
    check_counts(len(spec.circles), len(spec.rectangles), len(spec.moving))
    for i, obstacle in enumerate(spec.moving):
        if len(obstacle.waypoints) > MAX_WAYPOINTS:
            raise MapError(f"map.moving[{i}].waypoints: {len(obstacle.waypoints)} points: at most {MAX_WAYPOINTS} "
                           "(env.maps.limits.MAX_WAYPOINTS)")
    _check_extent(spec)
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    if not (x_lo < x_hi and y_lo < y_hi):
        raise MapError(f"map.bounds={[list(b) for b in spec.bounds]}: each range must be [low, high] with low < high")
    if spec.goal_radius <= 0:
        raise MapError(f"map.goal_radius={spec.goal_radius}: must be > 0")
    for i, (_, _, radius) in enumerate(spec.circles):
        if radius <= 0:
            raise MapError(f"map.circles[{i}]={list(spec.circles[i])}: radius must be > 0")
    for i, (x0, y0, x1, y1) in enumerate(spec.rectangles):
        if not (x0 < x1 and y0 < y1):
            raise MapError(f"map.rectangles[{i}]={list(spec.rectangles[i])}: need x_min < x_max and y_min < y_max")
    for label, point in (("start", spec.start), ("goal", spec.goal)):
        x, y = point
        if not (x_lo < x < x_hi and y_lo < y < y_hi):
            raise MapError(f"map.{label}={list(point)}: must lie strictly inside bounds {[list(b) for b in spec.bounds]}")
        distance = obstacle_distance_at(spec, point)
        if distance < 0:
            raise MapError(f"map.{label}={list(point)}: lies inside an obstacle")
        if distance == 0:  # the env's collision test counts a touch (uav_rl.env.geometry.segment_hits_*)
            raise MapError(f"map.{label}={list(point)}: lies on an obstacle's edge, where the UAV already collides")
    if math.dist(spec.start, spec.goal) <= spec.goal_radius:
        raise MapError(f"map.start={list(spec.start)}: lies inside the goal circle (goal {list(spec.goal)}, "
                       f"goal_radius {spec.goal_radius}); the episode would end before it starts")
    for i, obstacle in enumerate(spec.moving):
        _validate_moving(spec, obstacle, f"map.moving[{i}]")
    reason = unreachable_reason(spec)
    if reason is not None:
        raise MapError(f"map {spec.name!r}: the goal {list(spec.goal)} cannot be reached from the start "
                       f"{list(spec.start)} ({reason})")
    if uav_radius:
        _validate_body(spec, uav_radius)


def _validate_body(spec: MapSpec, uav_radius: float) -> None:
    """The checks of :func:`validate_map` that a body of ``uav_radius`` m adds to a map a point can fly."""
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    body = f"uav_radius={uav_radius:g} m"
    for label, point in (("start", spec.start), ("goal", spec.goal)):
        x, y = point
        near = [i for i, circle in enumerate(spec.circles) if _circle_distance(point, circle) <= uav_radius]
        if near:
            raise MapError(f"map.{label}={list(point)}: lies within {body} of circles[{near[0]}]")
        near = [i for i, box in enumerate(spec.rectangles) if _box_distance(point, box) <= uav_radius]
        if near:
            raise MapError(f"map.{label}={list(point)}: lies within {body} of rectangles[{near[0]}]")
        if min(x - x_lo, x_hi - x, y - y_lo, y_hi - y) <= uav_radius:
            raise MapError(f"map.{label}={list(point)}: lies within {body} of the bounds {[list(b) for b in spec.bounds]}")
    for i, obstacle in enumerate(spec.moving):
        at_start = math.dist(obstacle.position(0.0), spec.start)
        if at_start <= obstacle.radius + uav_radius:
            raise MapError(f"map.moving[{i}]: overlaps a body of {body} at the start {list(spec.start)} at t = 0 "
                           f"(centre {at_start:.1f} m away, radius {obstacle.radius})")
    from uav_rl.env.maps.tensors import grown_map  # torch: only a body's check pays for it

    reason = unreachable_reason(grown_map(spec, uav_radius))
    if reason is not None:
        raise MapError(f"map {spec.name!r}: the goal {list(spec.goal)} cannot be reached from the start "
                       f"{list(spec.start)} by a body of {body} ({reason})")


def _validate_moving(spec: MapSpec, obstacle: MovingObstacle, field: str) -> None:
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    if not math.isfinite(obstacle.radius) or obstacle.radius <= 0:
        raise MapError(f"{field}.radius={obstacle.radius}: must be > 0")
    if not math.isfinite(obstacle.speed) or obstacle.speed < 0:
        raise MapError(f"{field}.speed={obstacle.speed}: must be a finite number >= 0")
    if obstacle.mode not in MOVING_MODES:
        raise MapError(f"{field}.mode={obstacle.mode!r}: must be one of {list(MOVING_MODES)}")
    if not math.isfinite(obstacle.offset):
        raise MapError(f"{field}.offset={obstacle.offset}: must be a finite number")
    points = obstacle.waypoints
    if len(points) < 2:
        raise MapError(f"{field}.waypoints={[list(p) for p in points]}: needs at least 2 points")
    for j, (x, y) in enumerate(points):
        if not (x_lo <= x <= x_hi and y_lo <= y <= y_hi):
            raise MapError(f"{field}.waypoints[{j}]={[x, y]}: lies outside bounds {[list(b) for b in spec.bounds]}")
    for j, (a, b) in enumerate(obstacle.segments()):
        if a == b:
            raise MapError(f"{field}.waypoints: the segment {j} of the cycle has zero length (a point repeats "
                           f"{list(a)}; a loop's last point must not repeat its first)")
    at_start = math.dist(obstacle.position(0.0), spec.start)
    if at_start <= obstacle.radius:
        raise MapError(f"{field}: overlaps the start {list(spec.start)} at t = 0 (centre {at_start:.1f} m away, "
                       f"radius {obstacle.radius}); move its waypoints or offset")
    clearance = _polyline_distance(obstacle.segments(), spec.goal)
    if clearance <= obstacle.radius + spec.goal_radius:
        raise MapError(f"{field}: its path crosses the goal circle (passes {clearance:.1f} m from the goal centre, "
                       f"radius {obstacle.radius} + goal_radius {spec.goal_radius})")


def _polyline_distance(segments: list[tuple[tuple[float, float], tuple[float, float]]],
                       point: tuple[float, float]) -> float:
    """Distance from ``point`` to the nearest of ``segments``, m (float64)."""
    return min(_segment_distance(a, b, point) for a, b in segments)


# The distances below are the env's own (uav_rl/env/geometry.py), for one point, written out in the same operations
# in the same order so that they are the same numbers to the last bit: validation runs before torch is imported
# (``python -m uav_rl.fly`` never imports it).

def _segment_distance(start: tuple[float, float], end: tuple[float, float], point: tuple[float, float]) -> float:
    """``geometry.segment_point_distance`` in float64."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    fx, fy = point[0] - start[0], point[1] - start[1]
    inverse_length_sq = 1.0 / max(dx * dx + dy * dy, 1e-12)
    t = min(max((fx * dx + fy * dy) * inverse_length_sq, 0.0), 1.0)
    ex, ey = fx - t * dx, fy - t * dy
    return math.sqrt(ex * ex + ey * ey)


def _circle_distance(point: tuple[float, float], circle: tuple[float, float, float]) -> float:
    """``geometry.circle_signed_distance`` in float64 (negative inside)."""
    dx, dy = point[0] - circle[0], point[1] - circle[1]
    return math.sqrt(dx * dx + dy * dy) - circle[2]


def _box_distance(point: tuple[float, float], box: tuple[float, float, float, float]) -> float:
    """``geometry.rectangle_signed_distance`` in float64 (negative inside)."""
    qx = max(box[0] - point[0], point[0] - box[2])
    qy = max(box[1] - point[1], point[1] - box[3])
    ox, oy = max(qx, 0.0), max(qy, 0.0)
    return math.sqrt(ox * ox + oy * oy) + min(max(qx, qy), 0.0)


def obstacle_distance_at(spec: MapSpec, point: tuple[float, float]) -> float:
    """Signed distance from ``point`` to the nearest obstacle surface (inf when the map has no obstacles), in the
    env's float32 (``geometry.obstacle_distance``): 0 exactly where the env's tests count a touch."""
    f32 = np.float32
    x, y = f32(point[0]), f32(point[1])
    nearest = f32(np.inf)
    if spec.circles:
        circles = np.asarray(spec.circles, f32)
        dx, dy = x - circles[:, 0], y - circles[:, 1]
        nearest = min(nearest, (np.sqrt(dx * dx + dy * dy) - circles[:, 2]).min())
    if spec.rectangles:
        boxes = np.asarray(spec.rectangles, f32)
        qx = np.maximum(boxes[:, 0] - x, x - boxes[:, 2])
        qy = np.maximum(boxes[:, 1] - y, y - boxes[:, 3])
        ox, oy = np.maximum(qx, f32(0)), np.maximum(qy, f32(0))
        nearest = min(nearest, (np.sqrt(ox * ox + oy * oy) + np.minimum(np.maximum(qx, qy), f32(0))).min())
    return float(nearest)
