"""Whether the goal can be reached from the start: exactly for a loaded map, on a grid for generated batches.

A loaded map is checked exactly for a point UAV (:func:`unreachable_reason`): start and goal are apart exactly
when a ring of touching obstacles, or a chain of them from bound to bound, lies between them; no gap is too
narrow and no start too close to an obstacle, as long as it does not touch one. Pure Python and numpy (a map is
validated before torch is imported). The generator's batches use a flood fill over free grid cells instead
(:mod:`uav_rl.env.maps.flood_fill`).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from uav_rl.env.maps.spec import MapSpec

Point = tuple[float, float]
Box = tuple[float, float, float, float]
"""An axis-aligned box (x_min, y_min, x_max, y_max), m."""
Disc = tuple[float, float, float]
"""A disc (x, y, radius), m."""

BROAD_PHASE_SLACK = 1e-3
"""How much each obstacle's bounding box grows in the broad phase of :func:`unreachable_reason`, m: far above
float64 rounding at any allowed coordinate, so no touching pair is missed (the exact test decides the rest)."""
FRAME_WIDTH = 1.0
"""Width of the four boxes that stand for the outside of the bounds in :func:`unreachable_reason`, m (any
width > 0 gives the same answer: they only need to close a frame around the bounds)."""


def goal_reachable(spec: MapSpec) -> bool:
    """Whether a point UAV can fly from the start to the goal's centre without touching a static obstacle or
    the bounds (patrols are not in the way for good). See :func:`unreachable_reason`."""
    return unreachable_reason(spec) is None


def unreachable_reason(spec: MapSpec) -> str | None:
    """Why the goal cannot be reached from the start (None when it can), for a point UAV among the static
    obstacles, the start and the goal outside every obstacle and strictly inside the bounds.

    Exact, by topology rather than a grid: the free space is the open bounds less the closed obstacles.
    Start and goal lie in different parts of it exactly when some closed curve inside the obstacles (and the
    outside of the bounds) winds around one a different number of times than around the other (Alexander
    duality); every such curve can be drawn through the obstacles' centres and the points where touching
    obstacles meet (a union of convex sets, so this graph carries all its loops), and a curve's winding
    number is its sum of turning angles seen from the point, over 2π. So: one breadth-first walk over the
    graph of touching obstacles, comparing the winding numbers around the start and the goal of every loop
    an edge to a reached obstacle closes (winding numbers add over loops, so those loops decide for all).
    """
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    w = FRAME_WIDTH
    frame: list[Box] = [(x_lo - w, y_lo - w, x_lo, y_hi + w), (x_hi, y_lo - w, x_hi + w, y_hi + w),
                        (x_lo - w, y_lo - w, x_hi + w, y_lo), (x_lo - w, y_hi, x_hi + w, y_hi + w)]
    if _winding_apart(spec.circles, (*spec.rectangles, *frame), spec.start, spec.goal) is None:
        return None
    # Apart: by obstacles alone (a ring around one of them), or only with the bounds' help (a wall across).
    windings = _winding_apart(spec.circles, spec.rectangles, spec.start, spec.goal)
    if windings is None:
        return "obstacles and the bounds wall the start off from the goal"
    around_start, around_goal = windings
    if around_goal == 0:
        return "the start is enclosed by obstacles"
    if around_start == 0:
        return "the goal is enclosed by obstacles"
    return "the start and the goal are enclosed by different rings of obstacles"


def _winding_apart(discs: tuple[Disc, ...], boxes: tuple[Box, ...], start: Point,
                   goal: Point) -> tuple[int, int] | None:
    """The winding numbers around ``start`` and ``goal`` of a loop through touching obstacles that winds
    around them differently, or None when there is none (they are connected outside the obstacles)."""
    shapes: list[Disc | Box] = [*discs, *boxes]
    centres = [_centre(shape) for shape in shapes]
    # edges[i]: (j, turning angle seen from start, from goal) of the path centre i -> meeting point -> j.
    edges: list[list[tuple[int, float, float]]] = [[] for _ in shapes]
    for i, j in _touching_candidates(shapes):
        meeting = _meeting_point(shapes[i], shapes[j])
        if meeting is None:
            continue
        turn_start, turn_goal = (_turn(point, centres[i], meeting) + _turn(point, meeting, centres[j])
                                 for point in (start, goal))
        edges[i].append((j, turn_start, turn_goal))
        edges[j].append((i, -turn_start, -turn_goal))
    # Breadth-first over each group of touching obstacles: a node's potential is the turning summed along the
    # tree path to it; an edge to a node already reached closes a loop whose winding is the difference.
    potential: list[Point | None] = [None] * len(shapes)
    for root in range(len(shapes)):
        if potential[root] is not None:
            continue
        potential[root] = (0.0, 0.0)
        queue = deque([root])
        while queue:
            node = queue.popleft()
            here = potential[node]
            assert here is not None
            for other, turn_start, turn_goal in edges[node]:
                there = potential[other]
                if there is None:
                    potential[other] = (here[0] + turn_start, here[1] + turn_goal)
                    queue.append(other)
                    continue
                around_start = round((here[0] + turn_start - there[0]) / (2 * math.pi))
                around_goal = round((here[1] + turn_goal - there[1]) / (2 * math.pi))
                if around_start != around_goal:
                    return around_start, around_goal
    return None


def _touching_candidates(shapes: list[Disc | Box]) -> list[tuple[int, int]]:
    """The pairs ``(i, j)``, ``i < j`` in :func:`itertools.combinations` order, whose bounding boxes (grown by
    :data:`BROAD_PHASE_SLACK`) overlap: a superset of the pairs that touch, found with one vectorised test per
    shape instead of a Python call per pair."""
    if len(shapes) < 2:
        return []
    extent = np.array([(s[0] - s[2], s[1] - s[2], s[0] + s[2], s[1] + s[2]) if len(s) == 3 else s for s in shapes],
                      dtype=np.float64)
    low, high = extent[:, :2] - BROAD_PHASE_SLACK, extent[:, 2:] + BROAD_PHASE_SLACK
    pairs: list[tuple[int, int]] = []
    for i in range(len(shapes) - 1):
        overlap = ((low[i + 1:] <= high[i]) & (high[i + 1:] >= low[i])).all(-1)
        pairs.extend((i, int(j)) for j in np.flatnonzero(overlap) + i + 1)
    return pairs


def _centre(shape: Disc | Box) -> Point:
    if len(shape) == 3:
        return shape[0], shape[1]
    return (shape[0] + shape[2]) / 2, (shape[1] + shape[3]) / 2


def _meeting_point(a: Disc | Box, b: Disc | Box) -> Point | None:
    """A point both closed obstacles hold (segments to it from their centres stay inside them), or None."""
    if len(a) == 3:
        return _disc_meets_disc(a, b) if len(b) == 3 else _disc_meets_box(a, b)
    return _disc_meets_box(b, a) if len(b) == 3 else _box_meets_box(a, b)


def _disc_meets_disc(a: Disc, b: Disc) -> Point | None:
    if math.dist(a[:2], b[:2]) > a[2] + b[2]:
        return None
    share = a[2] / (a[2] + b[2])  # along the line of centres: within a[2] of a's centre and b[2] of b's
    return a[0] + share * (b[0] - a[0]), a[1] + share * (b[1] - a[1])


def _disc_meets_box(disc: Disc, box: Box) -> Point | None:
    nearest = (min(max(disc[0], box[0]), box[2]), min(max(disc[1], box[1]), box[3]))  # the box's to the disc
    return nearest if math.dist(nearest, disc[:2]) <= disc[2] else None


def _box_meets_box(a: Box, b: Box) -> Point | None:
    x_low, x_high = max(a[0], b[0]), min(a[2], b[2])
    y_low, y_high = max(a[1], b[1]), min(a[3], b[3])
    if x_low > x_high or y_low > y_high:
        return None
    return (x_low + x_high) / 2, (y_low + y_high) / 2


def _turn(point: Point, a: Point, b: Point) -> float:
    """The signed angle the segment ``a -> b`` turns through seen from ``point`` (not on it), in (-π, π)."""
    ax, ay, bx, by = a[0] - point[0], a[1] - point[1], b[0] - point[0], b[1] - point[1]
    return math.atan2(ax * by - ay * bx, ax * bx + ay * by)
