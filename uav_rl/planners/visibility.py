"""A geometric lower bound on the length of any path to the goal: a visibility-graph shortest path.

No turn limit, no speed: only the obstacles. Each circle is replaced by its inscribed regular polygon
(vertices on the circle), a subset of the disc, so the relaxed free space contains the real one; the
shortest path among polygons runs through their vertices, found by Dijkstra on the visibility graph.
Edges are kept when they miss every polygon's incircle and every rectangle's interior: a superset of the
exact polygon visibility edges, which can only shorten the graph distance. So the result never exceeds
the length of any collision-free path, flyable or not: a yardstick for path optimality (``ratio >= 1``).

Reaching the goal circle rather than its centre: any path ending at a point q of the goal circle extends
to the centre by |q - g| <= r_goal inside the circle, hence ``bound = d(start, goal) - r_goal``. Obstacles
that overlap the goal circle (or hold the start) are dropped for this argument: fewer obstacles, a lower
bound still.

The graph is bounded before it is built (:data:`~uav_rl.env.maps.limits.VISIBILITY_MAX_NODES` nodes and
:data:`~uav_rl.env.maps.limits.VISIBILITY_MAX_TESTS` segment-obstacle tests): a map with more obstacles than
that allows gets fewer polygon sides per circle (a coarser inscribed polygon, a lower bound still), and one
with too many even for triangles gets the straight-line bound ``d(start, goal) - r_goal``
(``polygon_sides = 0``).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from uav_rl.env.maps import MapSpec
from uav_rl.env.maps.limits import VISIBILITY_MAX_NODES, VISIBILITY_MAX_TESTS


@dataclass(frozen=True)
class LowerBound:
    length: float
    """Lower bound on the length of any collision-free path from start into the goal circle, m."""
    path: np.ndarray
    """[K, 2] vertices of the relaxed shortest path, start first, goal centre last (only the start when
    ``length`` is inf: the goal is enclosed even in the relaxed space)."""
    polygon_sides: int
    """Sides of each circle's polygon (0: too many obstacles for the graph, the straight-line bound)."""


def affordable_sides(circles: int, boxes: int, polygon_sides: int) -> int:
    """The most polygon sides, up to ``polygon_sides``, whose graph stays within the limits (0: not even 3)."""
    for sides in range(polygon_sides, 2, -1):
        nodes = 2 + sides * circles + 4 * boxes
        if nodes <= VISIBILITY_MAX_NODES and nodes * (nodes - 1) // 2 * (circles + boxes) <= VISIBILITY_MAX_TESTS:
            return sides
    return 0


def _segments_miss_discs(a: np.ndarray, b: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """[P] True where segment a_p-b_p stays outside every open disc (touching is allowed)."""
    if len(radii) == 0:
        return np.ones(len(a), dtype=bool)
    d = (b - a)[:, None, :]  # [P, 1, 2]
    w = centres[None, :, :] - a[:, None, :]  # [P, C, 2]
    length2 = np.maximum((d * d).sum(-1), 1e-12)
    t = np.clip((w * d).sum(-1) / length2, 0.0, 1.0)
    closest = a[:, None, :] + t[..., None] * d
    dist2 = ((centres[None] - closest) ** 2).sum(-1)
    return (dist2 >= (radii[None] * (1 - 1e-9)) ** 2).all(-1)


def _segments_miss_boxes(a: np.ndarray, b: np.ndarray, boxes: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """[P] True where segment a_p-b_p never enters the open interior of any box (faces may be followed)."""
    if len(boxes) == 0:
        return np.ones(len(a), dtype=bool)
    lo, hi = boxes[None, :, :2] + eps, boxes[None, :, 2:] - eps  # [1, B, 2]
    d = (b - a)[:, None, :]
    origin = a[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / d, (hi - origin) / d
    parallel = np.abs(d) < 1e-12
    inside = (origin > lo) & (origin < hi)
    t_near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2))
    t_far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2))
    enter = np.maximum(t_near.max(-1), 0.0)
    leave = np.minimum(t_far.min(-1), 1.0)
    return ~(enter < leave).any(-1)


def _relevant(spec: MapSpec) -> tuple[np.ndarray, np.ndarray]:
    """Circles and rectangles that neither overlap the goal circle nor contain the start."""
    goal, start, r_goal = np.asarray(spec.goal), np.asarray(spec.start), spec.goal_radius
    circles = [c for c in spec.circles
               if math.dist(c[:2], goal) > c[2] + r_goal and math.dist(c[:2], start) > c[2]]

    def box_distance(box: tuple[float, ...], point: np.ndarray) -> float:
        dx = max(box[0] - point[0], 0.0, point[0] - box[2])
        dy = max(box[1] - point[1], 0.0, point[1] - box[3])
        return math.hypot(dx, dy)

    boxes = [r for r in spec.rectangles if box_distance(r, goal) > r_goal and box_distance(r, start) > 0]
    return np.asarray(circles, dtype=float).reshape(-1, 3), np.asarray(boxes, dtype=float).reshape(-1, 4)


def visibility_lower_bound(spec: MapSpec, *, polygon_sides: int = 32, uav_radius: float = 0.0) -> LowerBound:
    """The visibility-graph lower bound of ``spec`` (see the module docstring) for a body of ``uav_radius`` m: the
    bound of the map whose obstacles are grown by it (:func:`~uav_rl.env.maps.tensors.grown_map`: circles of
    r + radius; each box as two boxes and four corner circles, the exact rounded box, which the relaxation above
    keeps a lower bound)."""
    if polygon_sides < 3:
        raise ValueError(f"polygon_sides={polygon_sides}: must be >= 3")
    if uav_radius:
        from uav_rl.env.maps.tensors import grown_map  # torch: a point's bound (fly's) does without it

        spec = grown_map(spec, uav_radius)
    circles, boxes = _relevant(spec)
    polygon_sides = affordable_sides(len(circles), len(boxes), polygon_sides)
    if polygon_sides == 0:
        straight = max(math.dist(spec.start, spec.goal) - spec.goal_radius, 0.0)
        return LowerBound(length=straight, path=np.asarray([spec.start, spec.goal], dtype=float), polygon_sides=0)
    angles = 2 * math.pi * np.arange(polygon_sides) / polygon_sides
    ring = np.stack([np.cos(angles), np.sin(angles)], -1)  # [n, 2]
    polygon_vertices = (circles[:, None, :2] + circles[:, None, 2:3] * ring[None]).reshape(-1, 2)
    corners = np.concatenate([boxes[:, [0, 1]], boxes[:, [2, 1]], boxes[:, [2, 3]], boxes[:, [0, 3]]])
    nodes = np.concatenate([np.asarray([spec.start, spec.goal], dtype=float), polygon_vertices, corners])
    n = len(nodes)
    i, j = np.triu_indices(n, k=1)
    incircle = circles[:, 2] * math.cos(math.pi / polygon_sides)
    visible = np.empty(len(i), dtype=bool)
    chunk = max(1, 2_000_000 // max(len(circles) + len(boxes), 1))  # pairs per call: bounded memory on big maps
    for lo in range(0, len(i), chunk):
        a, b = nodes[i[lo:lo + chunk]], nodes[j[lo:lo + chunk]]
        visible[lo:lo + chunk] = _segments_miss_discs(a, b, circles[:, :2], incircle) & _segments_miss_boxes(a, b, boxes)
    a, b = nodes[i], nodes[j]
    weights = np.full((n, n), np.inf)
    lengths = np.linalg.norm(b - a, axis=-1)
    weights[i[visible], j[visible]] = lengths[visible]
    weights[j[visible], i[visible]] = lengths[visible]
    distance, previous = _dijkstra(weights, source=0)
    if not math.isfinite(distance[1]):  # the goal is enclosed even in the relaxed space
        return LowerBound(length=math.inf, path=nodes[:1], polygon_sides=polygon_sides)
    path, node = [1], 1
    while node != 0:
        node = int(previous[node])
        path.append(node)
    return LowerBound(length=max(float(distance[1]) - spec.goal_radius, 0.0), path=nodes[path[::-1]],
                      polygon_sides=polygon_sides)


def _dijkstra(weights: np.ndarray, source: int) -> tuple[np.ndarray, np.ndarray]:
    n = len(weights)
    distance = np.full(n, np.inf)
    previous = np.full(n, -1)
    distance[source] = 0.0
    heap = [(0.0, source)]
    done = np.zeros(n, dtype=bool)
    while heap:
        d, u = heapq.heappop(heap)
        if done[u]:
            continue
        done[u] = True
        candidate = d + weights[u]
        better = (candidate < distance) & ~done
        distance[better] = candidate[better]
        previous[better] = u
        for v in np.flatnonzero(better):
            heapq.heappush(heap, (float(distance[v]), int(v)))
    return distance, previous
