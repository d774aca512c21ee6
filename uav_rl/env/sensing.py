"""The map a UAV knows (``map_knowledge=sensed``): a prior share of the obstacles, and the cells its lidar has seen.

Pure functions on tensors, batched over envs. The known map of env ``i`` is two things:

- ``known_obstacles [N, C + R]`` (bool, circles then rectangles): the obstacles known whole and exact before the
  flight (the ``sensing.prior`` share, drawn per episode by :func:`draw_prior`);
- ``known_cells [N, X, Y]`` (bool): the cells of a known-occupancy grid over the bounds (:class:`KnownGrid`) in
  which a beam of the mapping lidar ended on an obstacle not known before (:func:`scan`, :func:`mark`). A beam marks
  the cell it ends in, and only that one: the UAV learns an obstacle's surface where it has seen it, never what
  lies behind it.

Whatever plans reads :func:`known_world`: the known obstacles, and each run of marked cells as a box (so the
field, the swept tests of the shield and refiner, and hybrid A* meet the known map with the code that meets the
true one). Unknown cells are free: the free-space assumption of planning in unknown terrain. Moving obstacles are
not mapped; the sensors see them where they are, as with a full map.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import torch

from uav_rl.env import fields, geometry
from uav_rl.env.config import SensingConfig
from uav_rl.env.dynamics import TWO_PI
from uav_rl.env.world import World

INSIDE = 1e-3
"""How far past a beam's end point its cell is looked up, m: the end lies on the obstacle's surface, and the cell it
ends in is the one just beyond (float32 positions of a few km resolve ~1e-4 m)."""


class KnownGrid(NamedTuple):
    """The lattice of the known-occupancy grid: cell ``(i, j)`` spans ``origin + [i, i + 1) x [j, j + 1) x res``."""

    origin: torch.Tensor  # [1, 2]: the bounds' (x_lo, y_lo), m
    resolution: float  # m per cell
    shape: tuple[int, int]  # cells along x and y


class KnownCells(NamedTuple):
    """One env's known map as plain arrays, to draw or write: ``cells [X, Y]`` bool (numpy), cell ``(i, j)`` at
    ``origin + (i, j) x resolution``."""

    cells: Any
    origin: tuple[float, float]
    resolution: float
    known_obstacles: Any = None  # [C + R] bool: the obstacles known before the flight (None: not kept)


class Scan(NamedTuple):
    """One scan of the mapping lidar from each UAV."""

    ends: torch.Tensor  # [N, K, 2]: where each beam ended (its reach when it met nothing), m
    marks: torch.Tensor  # [N, K] bool: the beam ended on an obstacle not known before (its cell is to be marked)
    seen: torch.Tensor  # [N, C + R] bool: obstacles some beam ended on


def known_grid(bounds: torch.Tensor, resolution: float) -> KnownGrid:
    """The grid over ``bounds [1, 4]`` at ``resolution`` m (the geodesic field's lattice at the same resolution)."""
    return KnownGrid(bounds[:1, :2].clone(), resolution, fields.grid_shape(bounds[:1], resolution))


def obstacle_slots(world: World) -> int:
    """Entries of ``known_obstacles``: the world's circle slots, then its rectangle slots."""
    return world.circles.shape[1] + world.rectangles.shape[1]


def draw_prior(world: World, rows: int, prior: float, generator: torch.Generator, *,
               prior_max: float | None = None) -> torch.Tensor:
    """Which obstacle slots ``rows`` episodes know before the flight: each independently with probability ``prior``
    (with ``prior_max``, a probability drawn per episode uniformly in [prior, prior_max]), ``[rows, C + R]`` bool
    (padding slots may read True: they are not obstacles, whatever is known of them)."""
    slots, device = obstacle_slots(world), world.goal.device
    share: torch.Tensor | float = prior
    if prior_max is not None:
        share = prior + (prior_max - prior) * torch.rand(rows, 1, generator=generator, device=device)
    draw = torch.rand(rows, slots, generator=generator, device=device)
    return draw < share


def beam_directions(heading: torch.Tensor, rays: int) -> torch.Tensor:
    """Unit directions ``[N, K, 2]`` of ``rays`` beams evenly over 360 deg, the first along the heading ``[N, 1]``."""
    angles = heading + torch.arange(rays, device=heading.device, dtype=heading.dtype) * (TWO_PI / rays)
    return torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)


def scan(position: torch.Tensor, heading: torch.Tensor, world: World, known_obstacles: torch.Tensor,
         sensing: SensingConfig) -> Scan:
    """The mapping lidar's beams from ``position [N, 2]``: where each ends on a static obstacle (as it is, not grown)
    within ``sensing.range``, and which of those ends are on obstacles not known before. The bounds end no beam
    (they are known)."""
    directions = beam_directions(heading, sensing.rays)
    reach = sensing.range
    open_bounds = torch.cat([position - 2 * reach, position + 2 * reach], dim=-1)  # no bound within reach
    distance = geometry.ray_distances(position, directions, world.circles, world.rectangles, open_bounds, reach)
    hit = distance < reach
    ends = position.unsqueeze(1) + distance.unsqueeze(-1) * directions
    inside = ends + INSIDE * directions
    # The obstacle each beam ended on: the one the point just past its end lies deepest in.
    depth = torch.cat([geometry.circle_signed_distance(inside, world.circles.unsqueeze(1)),
                       geometry.rectangle_signed_distance(inside, world.rectangles.unsqueeze(1))], dim=-1)  # [N, K, S]
    which = depth.argmin(-1)
    n, slots = position.shape[0], depth.shape[-1]
    known = known_obstacles.expand(n, -1).gather(1, which)
    # Beams that met nothing land in one extra column, dropped after.
    seen = torch.zeros(n, slots + 1, dtype=torch.bool, device=position.device)
    seen.scatter_(1, torch.where(hit, which, slots), True)
    return Scan(ends, hit & ~known, seen[:, :slots])


def cells_of(points: torch.Tensor, directions: torch.Tensor, grid: KnownGrid) -> tuple[torch.Tensor, torch.Tensor]:
    """The grid cell each point ``[N, K, 2]`` lies in, looked up :data:`INSIDE` m further along ``directions``:
    flat indices ``[N, K]`` (i * Y + j) and whether the cell is on the grid ``[N, K]``."""
    nx, ny = grid.shape
    local = torch.floor((points + INSIDE * directions - grid.origin.unsqueeze(1)) / grid.resolution)
    i, j = local[..., 0], local[..., 1]
    on_grid = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    flat = (i.clamp(0, nx - 1) * ny + j.clamp(0, ny - 1)).long()
    return flat, on_grid


def mark(cells: torch.Tensor, found: Scan, heading: torch.Tensor, grid: KnownGrid, *,
         rays: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``cells [N, X, Y]`` with the cell each marking beam of ``found`` ended in set: ``(cells, newly [N, K])``, the new
    grid (a copy) and which beams marked a cell unknown before (two beams in one new cell: both)."""
    flat, on_grid = cells_of(found.ends, beam_directions(heading, rays), grid)
    marks = found.marks & on_grid
    grid_flat = cells.reshape(cells.shape[0], -1)
    newly = marks & ~grid_flat.gather(1, flat)
    out = grid_flat.clone()
    rows = torch.arange(cells.shape[0], device=cells.device).unsqueeze(1).expand_as(flat)
    out[rows[marks], flat[marks]] = True
    return out.reshape(cells.shape), newly


def cell_boxes(cells: torch.Tensor, grid: KnownGrid, *, offset: torch.Tensor | None = None) -> torch.Tensor:
    """The marked cells as boxes: each run of marked cells along y, per column of the grid, and the runs of the same
    extent in neighbouring columns as one box (a wall seen face on along x is one box, not one a column), ``[N, B,
    4]`` (x_lo, y_lo, x_hi, y_hi), padded with degenerate boxes to the batch's most ``B`` (0 when nothing is marked).
    The boxes do not overlap and their union is the marked cells, exactly: a segment meets one of them iff it meets a
    marked cell (a merged box's slab test is the union of its columns' tests, its outer faces being theirs to the
    bit; tests/test_known_boxes.py). ``offset [N, 2]`` (cells): ``cells`` is a part of the grid, its cell (0, 0) being cell ``offset`` of the
    grid (:func:`cells_near`)."""
    n, nx, ny = cells.shape
    before = torch.nn.functional.pad(cells[:, :, :-1], (1, 0))  # the cell below each, False off the grid
    after = torch.nn.functional.pad(cells[:, :, 1:], (0, 1))
    row, column, first = (cells & ~before).nonzero(as_tuple=True)  # ordered by (env, column, y): each run's first cell
    last = (cells & ~after).nonzero(as_tuple=True)[2]  # the same order: its last
    if not row.numel():
        return torch.zeros(n, 0, 4, device=cells.device)
    # A run continues the previous column's when that column holds a run of the same extent. The runs' keys are
    # in ascending order (a column's runs are disjoint), so the look-up is a binary search.
    key = ((row * nx + column) * ny + first) * ny + last
    left = key - ny * ny  # the same extent one column to the left
    continues = (column > 0) & (key[torch.searchsorted(key, left).clamp(max=key.numel() - 1)] == left)
    # The runs of one extent in order of column: each box is a chain of continuing runs, from its head to its tail.
    order = torch.argsort(((row * ny + first) * ny + last) * nx + column)
    heads = (~continues[order]).nonzero().squeeze(-1)
    tails = torch.cat([heads[1:] - 1, heads.new_tensor([order.numel() - 1])])
    row, first, last = row[order[heads]], first[order[heads]], last[order[heads]]
    x_lo, x_hi = column[order[heads]], column[order[tails]]
    runs = torch.bincount(row, minlength=n)
    boxes = torch.zeros(n, int(runs.max()), 4, device=cells.device)
    rank = torch.arange(row.numel(), device=cells.device) - (torch.cumsum(runs, 0) - runs)[row]
    if offset is not None:
        x_lo, x_hi, first, last = x_lo + offset[row, 0], x_hi + offset[row, 0], first + offset[row, 1], last + offset[row, 1]
    res, (x0, y0) = grid.resolution, grid.origin[0]
    # (x_hi as the last column's own far face, its x_lo plus a cell: a box's faces are its runs' faces, to the bit)
    corners = [x0 + x_lo.to(boxes.dtype) * res, y0 + first.to(boxes.dtype) * res,
               x0 + x_hi.to(boxes.dtype) * res + res, y0 + (last + 1).to(boxes.dtype) * res]
    boxes[row, rank] = torch.stack(corners, dim=-1)
    return boxes


def close_gaps(cells: torch.Tensor) -> torch.Tensor:
    """``cells [N, X, Y]`` with every unmarked cell between two marked ones (across it along x, y or a diagonal)
    marked too: the planners' view of the grid. Beams 5.6 deg apart (64 over 360 deg) end ~6 m apart on a face 60 m
    away, so a face seen once is a dotted line of cells; a way through a one-cell gap between two of its marks
    would run into the face. (A true gap that narrow is narrower than two cells, which no planner here flies.)"""
    padded = torch.nn.functional.pad(cells, (1, 1, 1, 1))
    nx, ny = cells.shape[1:]

    def at(dx: int, dy: int) -> torch.Tensor:  # the neighbour (dx, dy) cells away, unmarked off the grid
        return padded[:, 1 + dx:1 + dx + nx, 1 + dy:1 + dy + ny]

    between = (at(1, 0) & at(-1, 0)) | (at(0, 1) & at(0, -1)) | (at(1, 1) & at(-1, -1)) | (at(1, -1) & at(-1, 1))
    return cells | between


def cells_near(cells: torch.Tensor, grid: KnownGrid, position: torch.Tensor,
               reach: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The part of each env's grid around ``position [N, 2]`` that holds every cell within ``reach`` m, its gaps closed
    as :func:`close_gaps` closes the whole grid's: ``(cells [N, W, W], offset [N, 2])``, the part's cell (0, 0) being
    the grid's cell ``offset`` (off the grid: unmarked). A planner whose rollouts stay within ``reach`` meets the
    boxes of this part (:func:`cell_boxes`) where it would meet the whole grid's: the faces a run is cut at lie a cell
    or more beyond its reach."""
    half = math.ceil(reach / grid.resolution) + 1
    width, (nx, ny) = 2 * half + 1, grid.shape
    centre = torch.floor((position - grid.origin) / grid.resolution).long()
    limit = torch.tensor([nx - 1 + half, ny - 1 + half], device=cells.device)
    offset = torch.minimum(centre.clamp(min=-half), limit) - half  # a UAV off the grid: the part at its edge
    border = half + 2  # the part and one cell around it (for close_gaps) lie inside the padded grid
    padded = torch.nn.functional.pad(cells, (border, border, border, border))
    steps = torch.arange(width + 2, device=cells.device)
    i = (offset[:, :1] + border - 1 + steps).unsqueeze(-1)  # [N, W + 2, 1]
    j = (offset[:, 1:] + border - 1 + steps).unsqueeze(1)  # [N, 1, W + 2]
    rows = torch.arange(cells.shape[0], device=cells.device)[:, None, None]
    return close_gaps(padded[rows, i, j])[:, 1:-1, 1:-1], offset


def known_world(world: World, known_obstacles: torch.Tensor, cells: torch.Tensor, grid: KnownGrid, *,
                near: tuple[torch.Tensor, float] | None = None) -> World:
    """The world as the UAV knows it: its known obstacles (the others as padding), then the marked cells as boxes
    (:func:`cell_boxes`, after :func:`close_gaps`), with the true bounds, goal and patrols; leading dim N.
    ``near=(position [N, 2], reach)``: only the obstacles and boxes within ``reach`` m of each position, packed
    (:func:`cells_near`, :func:`near_boxes`, :func:`near_circles`), for a planner whose rollouts never fly farther:
    the same answers at a fraction of the swept tests."""
    prior = prior_world(world, known_obstacles)
    if near is None:
        boxes = cell_boxes(close_gaps(cells), grid)
    else:
        part, offset = cells_near(cells, grid, *near)
        boxes = cell_boxes(part, grid, offset=offset)
    rectangles = torch.cat([prior.rectangles, boxes.to(prior.rectangles.dtype)], dim=1)
    circles = prior.circles
    if near is not None:
        rectangles, circles = near_boxes(rectangles, *near), near_circles(circles, *near)
    return prior._replace(circles=circles, rectangles=rectangles)


def near_boxes(boxes: torch.Tensor, position: torch.Tensor, reach: float) -> torch.Tensor:
    """``boxes [N, B, 4]`` whose nearest point lies within ``reach`` m of ``position [N, 2]``, in their order, packed to
    the front and padded with degenerate boxes to the batch's most kept: ``[N, B', 4]``, ``B' <= B``."""
    low, high = boxes[..., :2], boxes[..., 2:]
    point = position.unsqueeze(1)
    gap = torch.maximum(low - point, point - high).clamp(min=0)  # per axis, 0 inside the box's extent
    return _packed(boxes, (torch.linalg.vector_norm(gap, dim=-1) <= reach) & geometry.real_rectangles(boxes))


def near_circles(circles: torch.Tensor, position: torch.Tensor, reach: float) -> torch.Tensor:
    """``circles [N, C, 3]`` whose nearest point lies within ``reach`` m of ``position [N, 2]``, packed as
    :func:`near_boxes` packs boxes (padding: radius 0): ``[N, C', 3]``."""
    apart = torch.linalg.vector_norm(circles[..., :2] - position.unsqueeze(1), dim=-1) - circles[..., 2]
    return _packed(circles, (apart <= reach) & geometry.real_circles(circles))


def _packed(items: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
    """The rows of ``items [N, K, D]`` that ``keep [N, K]`` holds, in their order, packed to the front and padded with
    zeros (padding, whatever the shape) to the batch's most kept."""
    counts = keep.sum(1)
    most = int(counts.max()) if items.shape[0] else 0
    order = torch.argsort((~keep).to(torch.int8), dim=1, stable=True)[:, :most]
    packed = items.gather(1, order.unsqueeze(-1).expand(-1, -1, items.shape[-1]))
    return packed.masked_fill((torch.arange(most, device=items.device) >= counts.unsqueeze(1)).unsqueeze(-1), 0.0)


def prior_world(world: World, known_obstacles: torch.Tensor) -> World:
    """``world`` with only the obstacles known before the flight (the others as padding); leading dim N."""
    n, c = known_obstacles.shape[0], world.circles.shape[1]
    circles = world.circles.expand(n, -1, -1)
    circles = torch.cat([circles[..., :2], circles[..., 2:] * known_obstacles[:, :c, None]], dim=-1)
    rectangles = torch.where(known_obstacles[:, c:, None], world.rectangles.expand(n, -1, -1), 0.0)
    return world._replace(circles=circles, rectangles=rectangles)


def stale(field: fields.GeodesicField, position: torch.Tensor, ends: torch.Tensor, newly: torch.Tensor, *,
          slack: float, cap: float) -> torch.Tensor:
    """Which envs' fields a newly known cell makes stale: ``[N]`` bool. A beam end ``ends [N, K, 2]`` that marked a new
    cell (``newly``) counts when a way from the UAV through it is within ``slack`` m of the field's shortest (its field
    value plus its distance to the UAV at most the UAV's own plus ``slack``): it may block the way the field
    shows; a cell off every such way changes nothing near the UAV."""
    blocking = torch.zeros(position.shape[0], dtype=torch.bool, device=position.device)
    rows = newly.any(-1).nonzero().squeeze(-1)  # only the envs that marked a new cell: the others' fields stay
    if not rows.numel():
        return blocking
    if field.distance.shape[0] > 1:  # one field per env
        field = field._replace(distance=field.distance[rows],
                               origin=field.origin[rows] if field.origin.shape[0] > 1 else field.origin)
    position, ends = position[rows], ends[rows]
    here = fields.sample(field, position.unsqueeze(1), cap=cap)  # [R, 1]
    there = fields.sample(field, ends, cap=cap)  # [R, K]
    through = there + torch.linalg.vector_norm(ends - position.unsqueeze(1), dim=-1)
    blocking[rows] = (newly[rows] & (through <= here + slack)).any(-1)
    return blocking


def discovered_share(seen: torch.Tensor, world: World) -> torch.Tensor:
    """Share of each env's real obstacles known (a priori or seen): ``seen [N, C + R]`` -> ``[N, 1]`` (1 with none)."""
    real = torch.cat([geometry.real_circles(world.circles), geometry.real_rectangles(world.rectangles)], dim=-1)
    real = real.expand(seen.shape[0], -1)
    count = real.sum(-1, keepdim=True)
    known = (seen & real).sum(-1, keepdim=True)
    return torch.where(count > 0, known / count.clamp(min=1), torch.ones_like(count, dtype=torch.float32)).float()


__all__ = ["INSIDE", "KnownCells", "KnownGrid", "Scan", "beam_directions", "cell_boxes", "cells_near", "cells_of",
           "close_gaps", "discovered_share", "draw_prior", "known_grid", "known_world", "mark", "near_boxes",
           "near_circles", "obstacle_slots", "prior_world", "scan", "stale"]
