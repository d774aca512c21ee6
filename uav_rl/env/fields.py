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

No grid is allocated before its cell count is checked against ``geodesic.max_cells``: a fixed map whose bounds
would need more cells (a 50 km square at 5 m: 1e8) is marched on the part of it around its obstacles and goal,
which holds every way around them, and one that still needs more is refused with one line.
"""

from __future__ import annotations

import functools
import logging
import math
from typing import NamedTuple

import numpy as np
import skfmm
import torch

from uav_rl.env import geometry
from uav_rl.env.config import GeodesicConfig
from uav_rl.env.maps.spec import MapError

_log = logging.getLogger(__name__)
_SUM_ELEMENTS = 1 << 24
"""Elements of the [B, K, X, Y] sums of :func:`_covered` done at once for a batch of layouts (64 MB of float32)."""


class GeodesicField(NamedTuple):
    """Geodesic distance to the goal surface on a grid: ``distance[b, i, j]`` at ``origin[b] + (i + ½, j + ½)·res``."""

    distance: torch.Tensor  # [B, NX, NY] m, inf inside obstacles and where unreachable
    origin: torch.Tensor  # [B, 2]: (x_lo, y_lo) of each layout's grid, m (the bounds' corner, or its window's)
    resolution: float  # m per cell


def grid_shape(bounds: torch.Tensor, resolution: float) -> tuple[int, int]:
    """Cells along x and y covering ``bounds`` ``[1, 4]`` = (x_lo, y_lo, x_hi, y_hi)."""
    x_lo, y_lo, x_hi, y_hi = bounds[0].tolist()
    return max(1, math.ceil((x_hi - x_lo) / resolution)), max(1, math.ceil((y_hi - y_lo) / resolution))


def field_shape(bounds: torch.Tensor, config: GeodesicConfig, *, side: float | None = None) -> tuple[int, int]:
    """The grid of one layout's field, on ``bounds`` or on a square window of ``side`` m, checked against the budget.

    Raises:
        MapError: more than ``config.max_cells`` cells.
    """
    if side is None:
        nx, ny = grid_shape(bounds, config.resolution)
        x_lo, y_lo, x_hi, y_hi = bounds[0].tolist()
        what = f"a {x_hi - x_lo:g} x {y_hi - y_lo:g} m map"
    else:
        nx = ny = max(1, math.ceil(side / config.resolution))
        what = f"a random layout's {side:g} m window"
    _check_cells(nx, ny, config, what)
    return nx, ny


def _check_cells(nx: int, ny: int, config: GeodesicConfig, what: str) -> None:
    if nx * ny > config.max_cells:
        raise MapError(f"geodesic.resolution={config.resolution!r}: the geodesic field of {what} would have {nx} x {ny}"
                       f" = {nx * ny:.3g} cells, more than geodesic.max_cells={config.max_cells}; raise "
                       "geodesic.resolution or geodesic.max_cells")


def geodesic_field(
    circles: torch.Tensor,
    rectangles: torch.Tensor,
    goal: torch.Tensor,
    goal_radius: torch.Tensor,
    bounds: torch.Tensor,
    config: GeodesicConfig,
    *,
    window: tuple[torch.Tensor, float] | None = None,
    uav_radius: float = 0.0,
) -> GeodesicField:
    """The field of each layout of a batch (around the obstacles grown by ``uav_radius``).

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
        uav_radius: the body's radius, m: the field is marched around the obstacles it meets
            (:func:`~uav_rl.env.geometry.grow`), ``inflation`` counted from their grown surfaces; the grid stays on
            ``bounds``.
    """
    circles, rectangles, _ = geometry.grow(circles, rectangles, bounds, uav_radius)
    grid = field_grid(circles, rectangles, goal, goal_radius, bounds, config, window=window)
    blocked, slow = covered_cells(grid, circles, rectangles, config)
    return march(grid, goal_level(grid, goal, goal_radius), blocked, slow, config)


class FieldGrid(NamedTuple):
    """The lattice a batch of fields is marched on: cell ``(i, j)`` of layout ``b`` centred at ``(xs[b, i], ys[b, j])``."""

    origin: torch.Tensor  # [1|B, 2]: each grid's (x_lo, y_lo), m
    xs: torch.Tensor  # [1|B, NX]: cell centres, m
    ys: torch.Tensor  # [1|B, NY]


def field_grid(circles: torch.Tensor, rectangles: torch.Tensor, goal: torch.Tensor, goal_radius: torch.Tensor,
               bounds: torch.Tensor, config: GeodesicConfig, *,
               window: tuple[torch.Tensor, float] | None = None) -> FieldGrid:
    """The grid :func:`geodesic_field` marches on (its arguments, the obstacles grown): the bounds' grid, a window of
    it per layout, or, for one layout on bounds of more than ``config.max_cells`` cells, the part around its
    obstacles."""
    resolution = config.resolution
    if window is None:
        nx, ny = grid_shape(bounds, resolution)
        origin = bounds[:, :2]
        if nx * ny > config.max_cells and goal.shape[0] == 1:
            origin, (nx, ny) = _obstacle_window(circles, rectangles, goal, goal_radius, bounds, config)
        else:
            field_shape(bounds, config)
    else:
        centres, side = window
        nx, ny = field_shape(bounds, config, side=side)
        # Inside the bounds and on their lattice: a window's cells are cells of the whole grid.
        lo, room = bounds[:, :2], (bounds[:, 2:] - bounds[:, :2]) / resolution - nx
        origin = lo + resolution * torch.minimum(torch.round((centres - resolution * nx / 2 - lo) / resolution).clamp(min=0),
                                                 room.floor().clamp(min=0))
    return grid_at(origin, (nx, ny), resolution)


def grid_at(origin: torch.Tensor, shape: tuple[int, int], resolution: float) -> FieldGrid:
    """The grid of ``shape`` cells of ``resolution`` m from ``origin [1|B, 2]``."""
    steps = [resolution * (torch.arange(n, device=origin.device) + 0.5) for n in shape]
    return FieldGrid(origin, origin[:, :1] + steps[0], origin[:, 1:] + steps[1])  # cell centres [1|B, NX], [1|B, NY]


def covered_cells(grid: FieldGrid, circles: torch.Tensor, rectangles: torch.Tensor,
                  config: GeodesicConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """``(blocked, slow)``, ``[B, NX, NY]`` bool: the cells of ``grid`` whose centre lies inside an obstacle (as given,
    grown already), and those within ``config.inflation`` of one, where the front slows to ``inflation_speed``."""
    return (_covered(grid.xs, grid.ys, circles, rectangles, 0.0),
            _covered(grid.xs, grid.ys, circles, rectangles, config.inflation))


def covered_by_cells(occupied: torch.Tensor, resolution: float, uav_radius: float,
                     config: GeodesicConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`covered_cells` of obstacles that are whole cells of the field's own grid, ``occupied [B, NX, NY]``, each
    grown by a body of ``uav_radius`` (as :func:`~uav_rl.env.geometry.grow` grows a box): the same masks as the cells
    tested as boxes, by a dilation. The test is made once, on a kernel of offsets around one cell
    (:func:`_cell_kernels`), and applied to every occupied cell by one convolution."""
    kernels = _cell_kernels(resolution, uav_radius, config.inflation, occupied.device)
    hits = torch.nn.functional.conv2d(occupied.unsqueeze(1).float(), kernels, padding=kernels.shape[-1] // 2)
    return hits[:, 0] > 0, hits[:, 1] > 0


@functools.lru_cache(maxsize=16)
def _cell_kernels(resolution: float, uav_radius: float, inflation: float, device: torch.device) -> torch.Tensor:
    """Which cells around an occupied cell :func:`covered_by_cells` covers, as a convolution's (flipped) kernels
    ``[2, 1, K, K]``: those whose centre lies inside the cell grown by ``uav_radius``, and within ``inflation`` of it."""
    reach = math.ceil((uav_radius + inflation) / resolution) + 1
    offsets = torch.arange(-reach, reach + 1, dtype=torch.float32, device=device)
    centres = (offsets + 0.5) * resolution  # the kernel's cell centres, the occupied cell spanning [0, resolution)
    cell = torch.tensor([[[0.0, 0.0, resolution, resolution]]], device=device)
    circles, boxes, _ = geometry.grow(cell.new_zeros(1, 0, 3), cell, cell.new_zeros(1, 4), uav_radius)
    kernels = [_covered_one(centres, centres, circles[0], boxes[0], margin) for margin in (0.0, inflation)]
    return torch.stack(kernels).float().flip(1, 2).unsqueeze(1)


def goal_level(grid: FieldGrid, goal: torch.Tensor, goal_radius: torch.Tensor) -> torch.Tensor:
    """The level set the front starts from: each cell centre's distance to the goal circle, ``[B, NX, NY]`` (zero on
    it, negative inside)."""
    xs, ys = grid.xs[:, :, None], grid.ys[:, None, :]
    to_goal = torch.sqrt((xs - goal[:, None, None, 0]) ** 2 + (ys - goal[:, None, None, 1]) ** 2)
    return to_goal - goal_radius.reshape(-1, 1, 1)


def march(grid: FieldGrid, level: torch.Tensor, blocked: torch.Tensor, slow: torch.Tensor,
          config: GeodesicConfig) -> GeodesicField:
    """The fields of a batch from :func:`goal_level` and :func:`covered_cells`' masks (``[B, NX, NY]``) on ``grid``."""
    return GeodesicField(travel_times(level, blocked, slow, config), grid.origin.expand(level.shape[0], 2).float().clone(),
                         config.resolution)


def travel_times(level: torch.Tensor, blocked: torch.Tensor, slow: torch.Tensor, config: GeodesicConfig) -> torch.Tensor:
    """The distances of :func:`march`, ``[B, NX, NY]`` float32 on ``level``'s device: fast marching, layout by layout
    (scikit-fmm, on the CPU)."""
    level_np = level.double().cpu().numpy()
    speed = torch.where(slow, config.inflation_speed, 1.0).double().cpu().numpy()
    blocked_np = blocked.cpu().numpy()
    out = np.full(level_np.shape, np.inf)
    for b in range(level_np.shape[0]):
        out[b] = _travel_time(level_np[b], speed[b], blocked_np[b], config.resolution)
    return torch.as_tensor(out, dtype=torch.float32, device=level.device)


def _obstacle_window(circles: torch.Tensor, rectangles: torch.Tensor, goal: torch.Tensor, goal_radius: torch.Tensor,
                     bounds: torch.Tensor, config: GeodesicConfig) -> tuple[torch.Tensor, tuple[int, int]]:
    """One layout's grid on the part of its bounds around its obstacles and goal circle: ``(origin [1, 2], (nx, ny))``.

    The box of every obstacle and the goal circle, grown by ``inflation`` and two cells (so its edge runs
    through free space at full speed), clipped to the bounds and on their lattice. Outside it there is only
    free space, so a shortest way between two points inside never needs to leave it (projecting a detour onto
    the convex box shortens it): the field inside is the field of the whole bounds, and :func:`sample` adds the
    straight distance to the box for points beyond.

    Raises:
        MapError: the box too needs more than ``config.max_cells`` cells.
    """
    resolution = config.resolution
    c = circles[0][geometry.real_circles(circles[0])]
    r = rectangles[0][geometry.real_rectangles(rectangles[0])]
    g = torch.cat([goal[0] - goal_radius.reshape(-1)[0], goal[0] + goal_radius.reshape(-1)[0]]).unsqueeze(0)
    boxes = torch.cat([torch.cat([c[:, :2] - c[:, 2:], c[:, :2] + c[:, 2:]], dim=-1), r, g.to(r.dtype)])  # [K, 4]
    margin = config.inflation + 2 * resolution
    x_lo, y_lo, x_hi, y_hi = bounds[0].tolist()
    full = grid_shape(bounds, resolution)
    low = ((boxes[:, :2].amin(0) - margin - bounds[0, :2]) / resolution).floor().tolist()
    high = ((boxes[:, 2:].amax(0) + margin - bounds[0, :2]) / resolution).ceil().tolist()
    first = [min(max(0, int(v)), n - 1) for v, n in zip(low, full, strict=True)]
    last = [min(max(f + 1, int(v)), n) for v, f, n in zip(high, first, full, strict=True)]
    nx, ny = last[0] - first[0], last[1] - first[1]
    part = f"the {nx * resolution:g} x {ny * resolution:g} m around the obstacles and the goal"
    _check_cells(nx, ny, config, f"{part} of a {x_hi - x_lo:g} x {y_hi - y_lo:g} m map")
    _log.warning("geodesic field: the %g x %g m bounds at %g m would need %.3g cells, more than geodesic.max_cells=%d; "
                 "marched on %s instead (beyond it, the straight distance to its edge is added)",
                 x_hi - x_lo, y_hi - y_lo, resolution, full[0] * full[1], config.max_cells, part)
    origin = bounds[:, :2] + resolution * torch.tensor([first], dtype=bounds.dtype, device=bounds.device)
    return origin, (nx, ny)


def _covered(xs: torch.Tensor, ys: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor,
             margin: float) -> torch.Tensor:
    """Cells whose centre lies within ``margin`` of an obstacle (inside it for 0): ``[B, NX, NY]`` bool, for cell
    centres ``xs [1|B, NX]`` and ``ys [1|B, NY]`` (increasing).

    Separable in x and y (outer products of per-axis terms), so it costs B x obstacles x cells additions and
    no per-point gathers. Rectangles grow by ``margin`` as boxes (square corners, slightly more than the
    rounded true offset); padding slots (size 0) cover nothing. One layout is covered obstacle by obstacle, each
    on the cells of its box only; a batch a few obstacle slots at a time: memory stays near the grid's.
    """
    if circles.shape[0] == 1 and rectangles.shape[0] == 1 and xs.shape[0] == 1 and ys.shape[0] == 1:
        return _covered_one(xs[0], ys[0], circles[0], rectangles[0], margin).unsqueeze(0)
    cx, cy, radius = circles[..., 0, None], circles[..., 1, None], circles[..., 2, None]  # [B, C, 1]
    xs, ys = xs[:, None, :], ys[:, None, :]  # [1|B, 1, X], [1|B, 1, Y]
    reach = torch.where(radius > 0, radius + margin, torch.zeros_like(radius)) ** 2
    dx2, dy2 = (xs - cx) ** 2, (ys - cy) ** 2  # [B, C, X], [B, C, Y]
    x_lo, y_lo, x_hi, y_hi = (rectangles[..., i, None] for i in range(4))  # [B, R, 1]
    real = geometry.real_rectangles(rectangles).unsqueeze(-1)
    within_x = (xs > x_lo - margin) & (xs < x_hi + margin) & real
    within_y = (ys > y_lo - margin) & (ys < y_hi + margin)
    batch = max(circles.shape[0], rectangles.shape[0], xs.shape[0], ys.shape[0])
    covered = torch.zeros(batch, xs.shape[-1], ys.shape[-1], dtype=torch.bool, device=xs.device)
    step = max(1, _SUM_ELEMENTS // max(covered.numel(), 1))
    for k in range(0, dx2.shape[1], step):
        covered |= (dx2[:, k:k + step, :, None] + dy2[:, k:k + step, None, :] < reach[:, k:k + step, None]).any(1)
    for k in range(0, within_x.shape[1], step):
        covered |= (within_x[:, k:k + step, :, None] & within_y[:, k:k + step, None, :]).any(1)
    return covered


def _covered_one(xs: torch.Tensor, ys: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor,
                 margin: float) -> torch.Tensor:
    """:func:`_covered` of one layout (``xs [X]``, ``ys [Y]``, ``circles [C, 3]``, ``rectangles [R, 4]``): the same
    test cell by cell, made only on each obstacle's box grown by one cell (no cell beyond can pass it)."""
    covered = torch.zeros(xs.shape[0], ys.shape[0], dtype=torch.bool, device=xs.device)
    pad = float(xs[1] - xs[0]) if xs.shape[0] > 1 else 1.0

    def cells(axis: torch.Tensor, low: float, high: float) -> slice:
        bounds = torch.tensor([low - pad, high + pad], dtype=axis.dtype, device=axis.device)
        first, last = torch.searchsorted(axis, bounds).tolist()
        return slice(first, last)

    for cx, cy, radius in circles[geometry.real_circles(circles)]:
        reach = (radius + margin) ** 2
        extent = float(radius) + margin
        i, j = cells(xs, float(cx) - extent, float(cx) + extent), cells(ys, float(cy) - extent, float(cy) + extent)
        covered[i, j] |= ((xs[i] - cx) ** 2)[:, None] + ((ys[j] - cy) ** 2)[None, :] < reach
    for x_lo, y_lo, x_hi, y_hi in rectangles[geometry.real_rectangles(rectangles)]:
        i = cells(xs, float(x_lo) - margin, float(x_hi) + margin)
        j = cells(ys, float(y_lo) - margin, float(y_hi) + margin)
        within_x = (xs[i] > x_lo - margin) & (xs[i] < x_hi + margin)
        within_y = (ys[j] > y_lo - margin) & (ys[j] < y_hi + margin)
        covered[i, j] |= within_x[:, None] & within_y[None, :]
    return covered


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
    result = np.ma.filled(times, np.inf).astype(np.float64, copy=False)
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
