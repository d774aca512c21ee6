"""Geodesic distance-to-goal fields: how far the goal is *around* the obstacles, per layout.

A reactive policy sees 150 m of rays; the geodesic field tells it which way round a concave pocket leads to
the goal, the global cue a search has. The paper's UAV state holds every obstacle, so a cue derived from the
map stays within its assumptions.

The field is the first-arrival time of a front started on the goal circle (the eikonal equation |∇T| = 1/F,
solved by fast marching with scikit-fmm) on a grid of ``resolution`` metres over the map's bounds: speed
F = 1 in free space, so T is the shortest obstacle-avoiding distance; F = ``inflation_speed`` within
``inflation`` metres of an obstacle surface, so paths hugging obstacles cost more and the field stays defined
where the UAV may still fly; cells inside obstacles and cells the front cannot reach are ``inf``.
Computed per layout: a fixed map once; a random map once per layout of its pool (again on resume, and for
each evaluation's freshly seeded pool).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import skfmm
import torch

from uav_rl.env.config import GeodesicConfig


class GeodesicField(NamedTuple):
    """Geodesic distance to the goal surface on a grid: ``distance[b, i, j]`` at ``origin[b] + (i + ½, j + ½)·res``."""

    distance: torch.Tensor  # [B, NX, NY] m, inf inside obstacles and where unreachable
    origin: torch.Tensor  # [B, 2]: (x_lo, y_lo) of each layout's grid, m (the bounds' corner, or its window's)
    resolution: float  # m per cell


def grid_shape(bounds: torch.Tensor, resolution: float) -> tuple[int, int]:
    """Cells along x and y covering ``bounds`` ``[1, 4]`` = (x_lo, y_lo, x_hi, y_hi)."""
    x_lo, y_lo, x_hi, y_hi = bounds[0].tolist()
    return max(1, math.ceil((x_hi - x_lo) / resolution)), max(1, math.ceil((y_hi - y_lo) / resolution))


def geodesic_field(
    circles: torch.Tensor,
    rectangles: torch.Tensor,
    goal: torch.Tensor,
    goal_radius: torch.Tensor,
    bounds: torch.Tensor,
    config: GeodesicConfig,
    *,
    window: tuple[torch.Tensor, float] | None = None,
) -> GeodesicField:
    """The field of each layout of a batch.

    Args:
        circles: ``[B, C, 3]`` (padding slots have radius 0 far away, as everywhere in the env).
        rectangles: ``[B, R, 4]``.
        goal: ``[B, 2]``; goal_radius: ``[1|B, 1]``.
        bounds: ``[1, 4]`` shared by the batch.
        config: grid resolution and obstacle inflation.
        window: ``(centres [B, 2], side m)``: march each layout only on a square of ``side`` metres around its
            centre (moved inside ``bounds`` and onto their lattice) instead of the whole bounds. A random layout's obstacles
            and goal lie near its start, so its field there is the same at a fraction of the cells; off the
            window :func:`sample` adds the straight distance to it.
    """
    device, resolution = goal.device, config.resolution
    if window is None:
        nx, ny = grid_shape(bounds, resolution)
        origin = bounds[:, :2]
    else:
        centres, side = window
        nx = ny = max(1, math.ceil(side / resolution))
        # Inside the bounds and on their lattice: a window's cells are cells of the whole grid.
        lo, room = bounds[:, :2], (bounds[:, 2:] - bounds[:, :2]) / resolution - nx
        origin = lo + resolution * torch.minimum(torch.round((centres - resolution * nx / 2 - lo) / resolution).clamp(min=0),
                                                 room.floor().clamp(min=0))
    xs = origin[:, :1] + resolution * (torch.arange(nx, device=device) + 0.5)  # cell centres [1|B, NX]
    ys = origin[:, 1:] + resolution * (torch.arange(ny, device=device) + 0.5)
    batch = goal.shape[0]
    blocked = _covered(xs, ys, circles, rectangles, 0.0)  # [B, NX, NY]
    slow = _covered(xs, ys, circles, rectangles, config.inflation)
    to_goal = torch.sqrt((xs[:, :, None] - goal[:, None, None, 0]) ** 2 + (ys[:, None, :] - goal[:, None, None, 1]) ** 2)
    level = (to_goal - goal_radius.reshape(-1, 1, 1)).double().cpu().numpy()  # zero on the goal circle
    speed = torch.where(slow, config.inflation_speed, 1.0).double().cpu().numpy()
    blocked_np = blocked.cpu().numpy()
    out = np.full((batch, nx, ny), np.inf)
    for b in range(batch):
        out[b] = _travel_time(level[b], speed[b], blocked_np[b], resolution)
    return GeodesicField(torch.as_tensor(out, dtype=torch.float32, device=device), origin.expand(batch, 2).float().clone(), resolution)


def _covered(xs: torch.Tensor, ys: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor,
             margin: float) -> torch.Tensor:
    """Cells whose centre lies within ``margin`` of an obstacle (inside it for 0): ``[B, NX, NY]`` bool, for cell
    centres ``xs [1|B, NX]`` and ``ys [1|B, NY]``.

    Separable in x and y (outer products of per-axis terms), so it costs B x obstacles x cells additions and
    no per-point gathers. Rectangles grow by ``margin`` as boxes (square corners, slightly more than the
    rounded true offset); padding slots (far away, size 0) cover nothing.
    """
    cx, cy, radius = circles[..., 0, None], circles[..., 1, None], circles[..., 2, None]  # [B, C, 1]
    xs, ys = xs[:, None, :], ys[:, None, :]  # [1|B, 1, X], [1|B, 1, Y]
    reach = torch.where(radius > 0, radius + margin, torch.zeros_like(radius)) ** 2
    near_circle = ((xs - cx) ** 2)[..., :, None] + ((ys - cy) ** 2)[..., None, :] < reach[..., None]  # [B, C, X, Y]
    x_lo, y_lo, x_hi, y_hi = (rectangles[..., i, None] for i in range(4))  # [B, R, 1]
    within_x = (xs > x_lo - margin) & (xs < x_hi + margin)
    within_y = (ys > y_lo - margin) & (ys < y_hi + margin)
    near_box = within_x[..., :, None] & within_y[..., None, :]  # [B, R, X, Y]
    return near_circle.any(1) | near_box.any(1)


def _travel_time(level: np.ndarray, speed: np.ndarray, blocked: np.ndarray, resolution: float) -> np.ndarray:
    """One layout's fast-marching arrival times from the zero level of ``level``; inf where blocked/unreached."""
    inside_goal = level <= 0
    if not (inside_goal & ~blocked).any():
        # The goal circle is smaller than a cell or covered by obstacles: start the front at the free cell
        # nearest to the goal centre.
        candidates = np.where(blocked, np.inf, level)
        if not np.isfinite(candidates).any():
            return np.full(level.shape, np.inf)
        index = np.unravel_index(np.argmin(candidates), level.shape)
        level = level - level[index] - 1e-3 * resolution
    try:
        times = skfmm.travel_time(np.ma.MaskedArray(level, blocked), speed, dx=resolution, order=1)
    except ValueError:  # every free cell at the goal is cut off by the mask: nothing to march from
        return np.full(level.shape, np.inf)
    result = np.ma.filled(times.astype(np.float64), np.inf)
    result[level <= 0] = 0.0  # on or inside the goal circle
    result[blocked] = np.inf
    return result


def sample(field: GeodesicField, points: torch.Tensor, *, cap: float) -> torch.Tensor:
    """Bilinear field value at ``points [B, P, 2]`` for a field of batch B or 1 (shared): ``[B, P]``, m.

    Corners that are ``inf`` (obstacle cells next to the UAV) are left out of the interpolation and the
    others re-weighted; a point whose four corners are all ``inf`` reads the best free cell of the 4 x 4
    around it plus the way there, and ``cap`` if there is none. Points off the grid add their straight
    distance to it. Everything stays finite.
    """
    distance, resolution = field.distance, field.resolution
    nx, ny = distance.shape[-2:]
    local = (points - field.origin.unsqueeze(1)) / resolution - 0.5  # grid coordinates of cell centres
    clamped = torch.stack([local[..., 0].clamp(0, nx - 1), local[..., 1].clamp(0, ny - 1)], dim=-1)
    outside = torch.linalg.vector_norm(local - clamped, dim=-1) * resolution  # m beyond the grid
    i0 = clamped[..., 0].floor().clamp(max=max(nx - 2, 0)).long()
    j0 = clamped[..., 1].floor().clamp(max=max(ny - 2, 0)).long()
    fx, fy = clamped[..., 0] - i0, clamped[..., 1] - j0
    flat = distance.reshape(distance.shape[0], -1).expand(points.shape[0], -1)
    total = torch.zeros_like(fx)
    weight = torch.zeros_like(fx)
    for di, dj, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        i, j = (i0 + di).clamp(max=nx - 1), (j0 + dj).clamp(max=ny - 1)
        value = flat.gather(1, i * ny + j)
        finite = torch.isfinite(value)
        total = total + torch.where(finite, w * value, 0.0)
        weight = weight + torch.where(finite, w, 0.0)
    inside = total / weight.clamp(min=1e-9)
    cornered = weight <= 1e-6
    # Rare: only those points search their 4 x 4 neighbourhood. On the CPU the test is cheap and the search runs on
    # those points alone; on a GPU the test would be a host sync per step, so there it always runs on every point
    # (16 more gathers, no sync). The same numbers either way.
    if not points.is_cpu:
        inside = torch.where(cornered, _nearest_free(flat, clamped, i0, j0, nx, ny, resolution), inside)
    elif bool(cornered.any()):
        rows, cols = cornered.nonzero(as_tuple=True)
        own = distance.reshape(distance.shape[0], -1)  # [B|1, X*Y]: not expanded over the points' batch
        searched = _nearest_free(own, clamped[rows, cols], i0[rows, cols], j0[rows, cols], nx, ny, resolution,
                                 rows=rows if own.shape[0] > 1 else torch.zeros_like(rows))
        inside = inside.index_put((rows, cols), searched)
    result: torch.Tensor = torch.where(torch.isfinite(inside), inside.clamp(max=cap), cap) + outside
    return result


def _nearest_free(flat: torch.Tensor, clamped: torch.Tensor, i0: torch.Tensor, j0: torch.Tensor, nx: int, ny: int,
                  resolution: float, rows: torch.Tensor | None = None) -> torch.Tensor:
    """Four obstacle corners (a gap narrower than a cell): the best free cell of the 4 x 4 around the point,
    plus the straight distance to it (inf if none). Points ``clamped [B, P, 2]`` (``i0``, ``j0`` ``[B, P]``)
    on the grid rows ``flat [B, X*Y]``; or, with ``rows [K]``, points ``[K, 2]`` each on its row of ``flat``."""
    nearby = torch.full(i0.shape, math.inf, device=flat.device)
    cells = flat.reshape(-1) if rows is not None else flat  # (flat may be an expanded view: no copy of it)
    for di in (-1, 0, 1, 2):
        for dj in (-1, 0, 1, 2):
            i, j = (i0 + di).clamp(0, nx - 1), (j0 + dj).clamp(0, ny - 1)
            offset = torch.stack([clamped[..., 0] - i, clamped[..., 1] - j], dim=-1)
            corner = flat.gather(1, i * ny + j) if rows is None else cells[rows * flat.shape[1] + i * ny + j]
            value = corner + torch.linalg.vector_norm(offset, dim=-1) * resolution
            nearby = torch.minimum(nearby, value)
    return nearby


def descent(field: GeodesicField, points: torch.Tensor, *, cap: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Field value ``[B, 1]`` and the unit direction of steepest descent ``[B, 2]`` at ``points [B, 2]``.

    The gradient is a central difference of :func:`sample` one cell either side; where it vanishes (a
    ridge, or a flat capped region) the direction is zero.
    """
    return descent_of(sample(field, descent_points(field, points), cap=cap), field.resolution)


def descent_points(field: GeodesicField, points: torch.Tensor) -> torch.Tensor:
    """Where :func:`descent` samples the field: each point and one cell either side on both axes, ``[B, 5, 2]``."""
    h = field.resolution
    offsets = torch.tensor([[0.0, 0.0], [h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]], device=points.device)
    return points.unsqueeze(1) + offsets


def descent_of(values: torch.Tensor, h: float) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`descent` from the field's values at :func:`descent_points` (``[B, 5]``)."""
    gradient = torch.stack([values[:, 1] - values[:, 2], values[:, 3] - values[:, 4]], dim=-1) / (2 * h)
    norm = torch.linalg.vector_norm(gradient, dim=-1, keepdim=True)
    direction = torch.where(norm > 1e-6, -gradient / norm.clamp(min=1e-6), 0.0)
    return values[:, :1], direction
