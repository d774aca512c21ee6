"""The geodesic distance-to-goal field of a map in numpy, as the env marches it for a fixed map
(``uav_rl/env/fields.py``): fast marching with scikit-fmm, sampled bilinearly. A sibling of ``observation.py`` (which
re-exports it), copied beside an exported model; numpy and scikit-fmm only."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import skfmm

try:  # as a package, or as the files copied beside the model
    from uav_rl.export.world import World, grow
except ImportError:
    from world import World, grow  # type: ignore[import-not-found,no-redef]

if TYPE_CHECKING:
    from uav_rl.export.observation import Settings

F32 = np.float32
FOLDED = 2  # the field's 4 x 4 search for a point whose 4 corners are all inside obstacles: -1 .. +2


@dataclass(frozen=True)
class Field:
    """Geodesic distance to the goal surface, ``distance[i, j]`` at ``origin + (i + ½, j + ½) · resolution`` (m;
    inf inside obstacles and where the front cannot reach)."""

    distance: np.ndarray  # [NX, NY] float32
    origin: np.ndarray  # [2] float32
    resolution: float


def geodesic_field(world: World, settings: Settings, *, uav_radius: float = 0.0) -> Field:
    """The field the env marches for a fixed map (``fields.geodesic_field``): fast marching from the goal circle,
    the front at ``inflation_speed`` within ``inflation`` m of an obstacle, blocked inside one; for a body of
    ``uav_radius`` m, around the obstacles grown by it (:func:`grow`; the grid stays on the bounds). The static
    obstacles only: patrols are not in the field.

    Raises:
        ValueError: the grid would exceed ``geodesic.max_cells``.
    """
    g = settings.geodesic
    resolution, inflation = float(g["resolution"]), float(g["inflation"])
    x_lo, y_lo, x_hi, y_hi = (float(v) for v in world.bounds)
    nx, ny = max(1, math.ceil((x_hi - x_lo) / resolution)), max(1, math.ceil((y_hi - y_lo) / resolution))
    if nx * ny > int(g["max_cells"]):
        raise ValueError(f"geodesic.max_cells={int(g['max_cells'])}: the field of this map needs {nx} x {ny} cells; "
                         "the numpy reference marches whole bounds only")
    origin = world.bounds[:2].copy()
    xs = origin[0] + F32(resolution) * (np.arange(nx, dtype=F32) + F32(0.5))
    ys = origin[1] + F32(resolution) * (np.arange(ny, dtype=F32) + F32(0.5))
    circles, rectangles, _ = grow(world.circles, world.rectangles, world.bounds, uav_radius)
    blocked, slow = _covered(xs, ys, circles, rectangles, 0.0), _covered(xs, ys, circles, rectangles, inflation)
    to_goal = np.sqrt((xs[:, None] - world.goal[0]) ** 2 + (ys[None, :] - world.goal[1]) ** 2)
    level = (to_goal - F32(world.goal_radius)).astype(np.float64)
    speed = np.where(slow, F32(g["inflation_speed"]), F32(1.0)).astype(np.float64)
    return Field(_travel_time(level, speed, blocked, resolution).astype(F32), origin, resolution)


def _covered(xs: np.ndarray, ys: np.ndarray, circles: np.ndarray, rectangles: np.ndarray,
             margin: float) -> np.ndarray:
    """Cells whose centre lies within ``margin`` of an obstacle (inside one for 0): ``[NX, NY]`` bool."""
    covered = np.zeros((len(xs), len(ys)), bool)
    m = F32(margin)
    for cx, cy, radius in circles[circles[:, 2] > 0]:
        reach = (radius + m) ** 2
        covered |= ((xs - cx) ** 2)[:, None] + ((ys - cy) ** 2)[None, :] < reach
    real = (rectangles[:, 0] < rectangles[:, 2]) & (rectangles[:, 1] < rectangles[:, 3])
    for x0, y0, x1, y1 in rectangles[real]:
        covered |= ((xs > x0 - m) & (xs < x1 + m))[:, None] & ((ys > y0 - m) & (ys < y1 + m))[None, :]
    return covered


def _travel_time(level: np.ndarray, speed: np.ndarray, blocked: np.ndarray, resolution: float) -> np.ndarray:
    """Fast-marching arrival times from the zero level of ``level`` (``fields._travel_time``)."""
    if not ((level <= 0) & ~blocked).any():  # the goal circle within a cell or covered: start at the nearest free cell
        candidates = np.where(blocked, np.inf, level)
        if not np.isfinite(candidates).any():
            return np.full(level.shape, np.inf)
        level = level - level[np.unravel_index(np.argmin(candidates), level.shape)] - 1e-3 * resolution
    try:
        times = skfmm.travel_time(np.ma.MaskedArray(level, blocked), speed, dx=resolution, order=1)
    except ValueError:  # every free cell at the goal is cut off
        return np.full(level.shape, np.inf)
    result = np.ma.filled(times.astype(np.float64), np.inf)
    result[level <= 0] = 0.0
    result[blocked] = np.inf
    return result


def sample(field: Field, points: np.ndarray, *, cap: float) -> np.ndarray:
    """The field at ``points [P, 2]`` (``fields.sample``): bilinear over the finite corners, a point among four
    obstacle corners the best free cell of the 4 x 4 around it plus the way there, ``cap`` if none, plus the
    straight distance for points off the grid: ``[P]`` m."""
    distance, h = field.distance, F32(field.resolution)
    nx, ny = distance.shape
    local = (points - field.origin) / h - F32(0.5)
    clamped = np.stack([np.clip(local[:, 0], 0, nx - 1), np.clip(local[:, 1], 0, ny - 1)], axis=-1).astype(F32)
    outside = np.linalg.norm(local - clamped, axis=-1).astype(F32) * h
    i0 = np.minimum(np.floor(clamped[:, 0]), max(nx - 2, 0)).astype(np.int64)
    j0 = np.minimum(np.floor(clamped[:, 1]), max(ny - 2, 0)).astype(np.int64)
    fx, fy = clamped[:, 0] - i0.astype(F32), clamped[:, 1] - j0.astype(F32)
    one = F32(1)
    weights = np.stack([(one - fx) * (one - fy), fx * (one - fy), (one - fx) * fy, fx * fy])  # [4, P]
    corners = distance[np.minimum(i0 + np.array([[0], [1], [0], [1]]), nx - 1),
                       np.minimum(j0 + np.array([[0], [0], [1], [1]]), ny - 1)]  # [4, P]
    finite = np.isfinite(corners)
    terms, shares = np.where(finite, corners, F32(0)) * weights, np.where(finite, weights, F32(0))
    # Summed corner by corner in the env's order (float32 sums are not associative).
    total = ((terms[0] + terms[1]) + terms[2]) + terms[3]
    weight = ((shares[0] + shares[1]) + shares[2]) + shares[3]
    inside = total / np.maximum(weight, F32(1e-9))
    cornered = weight <= 1e-6
    if cornered.any():
        nearby = np.full(len(points), np.inf, F32)
        for di in range(-1, FOLDED + 1):
            for dj in range(-1, FOLDED + 1):
                i, j = np.clip(i0 + di, 0, nx - 1), np.clip(j0 + dj, 0, ny - 1)
                offset = np.stack([clamped[:, 0] - i, clamped[:, 1] - j], axis=-1).astype(F32)
                nearby = np.minimum(nearby, distance[i, j] + np.linalg.norm(offset, axis=-1).astype(F32) * h)
        inside = np.where(cornered, nearby, inside)
    return (np.where(np.isfinite(inside), np.minimum(inside, F32(cap)), F32(cap)) + outside).astype(F32)
