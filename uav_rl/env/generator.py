"""The ``random`` map generator: batched layouts with a reachable goal (the generalist's training set).

Goals at a drawn distance and direction inside the bounds, circles and boxes in the start-goal box grown by
``margin``, and concave structures (U-shapes, dead-end corridors, walls with one gap) across the start-goal
line; obstacles too close to start or goal are dropped, and unreachable layouts are drawn again.
"""

from __future__ import annotations

import math

import torch

from uav_rl.env import geometry
from uav_rl.env.config import MIN_PATROL, RandomMapConfig
from uav_rl.env.maps import PAPER_BOUNDS, MapError
from uav_rl.env.maps.flood_fill import reachable_on_grid
from uav_rl.env.maps.tensors import PAD_COORDINATE, RandomLayouts
from uav_rl.env.moving import MovingTensors

__all__ = ["STRUCTURE_KINDS", "count_range", "random_layouts", "random_patrols"]


def random_layouts(
    num: int,
    config: RandomMapConfig,
    *,
    generator: torch.Generator,
    start: tuple[float, float] = (0.0, 0.0),
    bounds: tuple[tuple[float, float], tuple[float, float]] = PAPER_BOUNDS,
    device: torch.device | str = "cpu",
    level: float = 1.0,
    uav_radius: float = 0.0,
) -> RandomLayouts:
    """Sample ``num`` layouts with a reachable goal, batched (resampling only the failures).

    Obstacles that come within ``config.clearance`` of the start or goal are dropped (become padding);
    reachability is a flood fill on an occupancy grid of ``config.grid_cell`` metres, among the obstacles grown by
    ``uav_radius`` m (the body's radius: a gap it cannot pass is shut). ``level`` in (0, 1]
    narrows every obstacle count range to :func:`count_range` (a curriculum, ``env.curriculum``); the layouts'
    slots stay those of the full ranges.
    """
    goal = torch.empty(num, 2, device=device)
    circles = torch.empty(num, config.circle_slots, 3, device=device)
    rectangles = torch.empty(num, config.rectangle_slots, 4, device=device)
    pending = torch.arange(num, device=device)
    for _ in range(config.max_tries):
        layout = _sample_layouts(len(pending), config, generator, start, bounds, device, level)
        ok = reachable_on_grid(layout, config, start, bounds, uav_radius=uav_radius)
        accepted = pending[ok]
        goal[accepted], circles[accepted], rectangles[accepted] = (
            layout.goal[ok], layout.circles[ok], layout.rectangles[ok]
        )
        pending = pending[~ok]
        if len(pending) == 0:
            return RandomLayouts(goal, circles, rectangles)
    raise MapError(
        f"map=random: {len(pending)} layout(s) stayed unreachable after random.max_tries={config.max_tries}; "
        "lower random.num_circles / random.num_rectangles or their sizes"
    )


def _uniform(
    shape: tuple[int, ...], low: float, high: float, generator: torch.Generator, device: torch.device | str
) -> torch.Tensor:
    return low + (high - low) * torch.rand(shape, generator=generator, device=device)


def count_range(counts: tuple[int, int], level: float) -> tuple[int, int]:
    """The count range ``[low, high]`` at curriculum ``level``: ``[low, low + round(level x (high - low))]``
    (halves round up)."""
    low, high = counts
    return low, low + math.floor(level * (high - low) + 0.5)


def _count_mask(
    num: int, counts: tuple[int, int], generator: torch.Generator, device: torch.device | str, level: float = 1.0
) -> torch.Tensor:
    """Which of ``max(high, 1)`` slots hold an obstacle: a count per layout drawn from :func:`count_range`."""
    low, top = count_range(counts, level)
    drawn = torch.randint(low, top + 1, (num, 1), generator=generator, device=device)
    return torch.arange(max(counts[1], 1), device=device) < drawn


def _sample_layouts(
    num: int,
    config: RandomMapConfig,
    generator: torch.Generator,
    start: tuple[float, float],
    bounds: tuple[tuple[float, float], tuple[float, float]],
    device: torch.device | str,
    level: float,
) -> RandomLayouts:
    start_t = torch.tensor(start, dtype=torch.float32, device=device)
    goal = _sample_goals(num, config, generator, start_t, bounds, device)
    low = torch.minimum(goal, start_t) - config.margin  # [num, 2]
    high = torch.maximum(goal, start_t) + config.margin

    num_c, num_r = config.circle_slots, max(config.num_rectangles[1], 1)
    centres = low[:, None] + (high - low)[:, None] * torch.rand(num, num_c, 2, generator=generator, device=device)
    radii = _uniform((num, num_c, 1), *config.circle_radius, generator, device)
    circles = torch.cat([centres, radii], dim=-1)
    corner = low[:, None] + (high - low)[:, None] * torch.rand(num, num_r, 2, generator=generator, device=device)
    size = _uniform((num, num_r, 2), *config.rectangle_size, generator, device)
    rectangles = torch.cat([corner, corner + size], dim=-1)

    pad_c = torch.tensor([PAD_COORDINATE, PAD_COORDINATE, 0.0], device=device)
    pad_r = torch.full((4,), PAD_COORDINATE, device=device)
    keep_c = _count_mask(num, config.num_circles, generator, device, level)
    keep_r = _count_mask(num, config.num_rectangles, generator, device, level)
    if config.num_structures[1] > 0:
        walls, keep_walls = _sample_structures(num, config, generator, start_t, goal, device, level)
        rectangles, keep_r = torch.cat([rectangles, walls], dim=1), torch.cat([keep_r, keep_walls], dim=1)
    # Keep start and goal clear: drop obstacles whose surface comes within `clearance` of either.
    for point in (start_t.expand(num, 2), goal):
        keep_c &= geometry.circle_signed_distance(point, circles) > config.clearance
        keep_r &= geometry.rectangle_signed_distance(point, rectangles) > config.clearance
    circles = torch.where(keep_c[..., None], circles, pad_c)
    rectangles = torch.where(keep_r[..., None], rectangles, pad_r)
    return RandomLayouts(goal, circles, rectangles)


def _sample_goals(
    num: int,
    config: RandomMapConfig,
    generator: torch.Generator,
    start: torch.Tensor,
    bounds: tuple[tuple[float, float], tuple[float, float]],
    device: torch.device | str,
) -> torch.Tensor:
    """Goals at ``goal_distance`` from the start in a direction of ``goal_angle``, inside the bounds less
    ``clearance``: the ones outside are drawn again (no extra draws when none is outside)."""
    (x_lo, x_hi), (y_lo, y_hi) = bounds
    low = torch.tensor([x_lo, y_lo], device=device) + config.clearance
    high = torch.tensor([x_hi, y_hi], device=device) - config.clearance
    goal = torch.empty(num, 2, device=device)
    pending = torch.arange(num, device=device)
    for _ in range(100):
        count = len(pending)
        distance = _uniform((count, 1), *config.goal_distance, generator, device)
        angle = _uniform((count, 1), *config.goal_angle, generator, device)
        drawn = start + distance * torch.cat([torch.cos(angle), torch.sin(angle)], dim=-1)
        inside = ((drawn >= low) & (drawn <= high)).all(-1)
        goal[pending[inside]] = drawn[inside]
        pending = pending[~inside]
        if len(pending) == 0:
            return goal
    raise MapError(f"map=random: no goal at random.goal_distance={list(config.goal_distance)} in "
                   f"random.goal_angle={list(config.goal_angle)} lies inside the bounds {list(bounds)}")


# Concave structures, as boxes in a local frame: a along the start-goal axis (towards the goal), b across it;
# each box is (a_lo, b_lo, a_hi, b_hi) in units of (depth, width, thickness) combined below.
STRUCTURE_KINDS = ("u_shape", "corridor", "gap_wall")


def _sample_structures(
    num: int,
    config: RandomMapConfig,
    generator: torch.Generator,
    start: torch.Tensor,
    goal: torch.Tensor,
    device: torch.device | str,
    level: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Up to ``num_structures[1]`` concave structures per map, three wall rectangles each: ``[num, 3S, 4]``
    and which walls exist ``[num, 3S]``.

    A U-shape (and its narrow, deeper cousin, the dead-end corridor) opens towards the start with its back
    wall on the goal side, astride the start-goal line: the pocket a reactive policy flies into. A wall with
    one gap crosses the line. Walls are axis-aligned: the structure faces the dominant axis of the line.
    """
    count = max(config.num_structures[1], 1)
    shape = (num, count)
    kind = torch.randint(0, len(STRUCTURE_KINDS), shape, generator=generator, device=device)
    along = _uniform(shape, 0.35, 0.7, generator, device)  # where on the start-goal line
    lateral = _uniform(shape, -0.25, 0.25, generator, device)  # offset across it, in widths
    width = _uniform(shape, *config.structure_size, generator, device)
    depth = _uniform(shape, *config.structure_size, generator, device)
    gap = _uniform(shape, *config.gap, generator, device)
    gap_centre = _uniform(shape, -0.25, 0.25, generator, device)  # in widths
    corridor = kind == 1
    width = torch.where(corridor, (width / 2.5).clamp(min=config.gap[0]), width)
    depth = torch.where(corridor, depth * 1.5, depth)
    t = config.wall_thickness
    half_w, half_d = width / 2, depth / 2
    zero = torch.zeros_like(width)
    # U / corridor: back wall, two side walls. Gap wall: two pieces of one wall, across the line.
    u_boxes = torch.stack([
        torch.stack([half_d - t, -half_w, half_d, half_w], -1),
        torch.stack([-half_d, half_w - t, half_d, half_w], -1),
        torch.stack([-half_d, -half_w, half_d, -half_w + t], -1),
    ], dim=2)  # [num, S, 3, 4]
    g = gap_centre * width
    gap_boxes = torch.stack([
        torch.stack([-zero - t / 2, -width, zero + t / 2, g - gap / 2], -1),
        torch.stack([-zero - t / 2, g + gap / 2, zero + t / 2, width], -1),
        torch.stack([zero, zero, zero, zero], -1),
    ], dim=2)
    is_gap = (kind == 2)[..., None, None]
    boxes = torch.where(is_gap, gap_boxes, u_boxes)
    exists = torch.ones(num, count, 3, dtype=torch.bool, device=device)
    exists[..., 2] = kind != 2

    line = goal - start  # [num, 2]
    centre = start[None] + along[..., None] * line[:, None]  # [num, S, 2]
    x_major_1d = line[:, 0].abs() >= line[:, 1].abs()  # [num]: the structure faces along x
    towards = torch.where(x_major_1d, line[:, 0].sign(), line[:, 1].sign())
    sign = torch.where(towards == 0, 1.0, towards)[:, None, None]  # [num, 1, 1]: +1 if the goal is on +a
    x_major = x_major_1d[:, None, None]
    a_lo, b_lo, a_hi, b_hi = (boxes[..., i] for i in range(4))  # [num, S, 3]
    shift = (lateral * width)[..., None]
    a1, a2 = sign * a_lo, sign * a_hi
    b1, b2 = b_lo + shift, b_hi + shift
    a_min, a_max = torch.minimum(a1, a2), torch.maximum(a1, a2)
    cx, cy = centre[..., :1], centre[..., 1:]
    xm = x_major.expand_as(a_min)
    x_lo = torch.where(xm, cx + a_min, cx + b1)
    x_hi = torch.where(xm, cx + a_max, cx + b2)
    y_lo = torch.where(xm, cy + b1, cy + a_min)
    y_hi = torch.where(xm, cy + b2, cy + a_max)
    walls = torch.stack([x_lo, y_lo, x_hi, y_hi], dim=-1).reshape(num, 3 * count, 4)
    keep = exists & _count_mask(num, config.num_structures, generator, device, level)[..., None]
    return walls, keep.reshape(num, 3 * count)


def random_patrols(
    goal: torch.Tensor,
    goal_radius: float,
    config: RandomMapConfig,
    *,
    generator: torch.Generator,
    start: tuple[float, float] = (0.0, 0.0),
    bounds: tuple[tuple[float, float], tuple[float, float]] = PAPER_BOUNDS,
    level: float = 1.0,
) -> MovingTensors:
    """Up to ``num_moving[1]`` patrols per map of ``goal [B, 2]``: ``pingpong`` along straight lines across the
    start-goal line, at a random point of their cycle at t = 0.

    A line crosses the start-goal segment between 20 % and 80 % of its length, within 0.5 rad of the
    perpendicular; it is clipped to the bounds less its radius. Patrols that end up shorter than
    ``MIN_PATROL`` m, within ``clearance`` of the start at t = 0, or whose line passes within ``clearance`` of
    the goal circle are dropped (padding). Patrols fly over static obstacles (aircraft, radar zones).
    """
    num, m, device = goal.shape[0], config.moving_slots, goal.device
    start_t = torch.tensor(start, dtype=torch.float32, device=device)
    line = goal - start_t
    along = _uniform((num, m, 1), 0.2, 0.8, generator, device)
    centre = start_t + along * line[:, None]  # [B, M, 2]
    angle = torch.atan2(line[:, 1], line[:, 0])[:, None] + torch.pi / 2 + _uniform((num, m), -0.5, 0.5, generator, device)
    direction = torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1)
    half = _uniform((num, m, 1), *config.moving_span, generator, device) / 2
    radius = _uniform((num, m), *config.moving_radius, generator, device)
    speed = _uniform((num, m), *config.moving_speed, generator, device)
    phase = torch.rand(num, m, generator=generator, device=device)
    keep = _count_mask(num, config.num_moving, generator, device, level)[:, :m]
    (x_lo, x_hi), (y_lo, y_hi) = bounds
    low = torch.tensor([x_lo, y_lo], device=device) + radius[..., None]
    high = torch.tensor([x_hi, y_hi], device=device) - radius[..., None]
    a = torch.maximum(torch.minimum(centre - half * direction, high), low)
    b = torch.maximum(torch.minimum(centre + half * direction, high), low)
    length = torch.linalg.vector_norm(b - a, dim=-1)  # [B, M]
    period = 2 * length.clamp(min=1e-3)
    offset = phase * period
    # Where each patrol is at t = 0: on the way out (a -> b) or back.
    out_way = offset <= length
    u = torch.where(out_way, offset, period - offset) / length.clamp(min=1e-3)
    at_zero = a + u[..., None] * (b - a)
    keep &= length >= MIN_PATROL
    keep &= torch.linalg.vector_norm(at_zero - start_t, dim=-1) > radius + config.clearance
    to_goal = geometry.segment_point_distance(a, b, goal[:, None, None, :]).squeeze(-1)
    keep &= to_goal > radius + goal_radius + config.clearance
    unit = (b - a) / length.clamp(min=1e-3)[..., None]
    pad = torch.full((2,), PAD_COORDINATE, device=device)
    starts = torch.stack([torch.where(keep[..., None], a, pad), torch.where(keep[..., None], b, pad)], dim=2)
    directions = torch.where(keep[..., None, None], torch.stack([unit, -unit], dim=2), 0.0)
    length = torch.where(keep, length, 0.0)
    period = torch.where(keep, period, 1.0)
    arc = torch.stack([torch.zeros_like(length), torch.where(keep, length, 1.0)], dim=-1)
    lengths = torch.stack([length, length], dim=-1)
    segments = torch.cat([starts, directions, arc.unsqueeze(-1), lengths.unsqueeze(-1)], dim=-1)
    return MovingTensors(
        radius=torch.where(keep, radius, 0.0),
        speed=torch.where(keep, speed, 0.0),
        offset=torch.where(keep, offset, 0.0),
        period=period,
        segments=segments,
        pingpong=torch.ones(num, m, dtype=torch.bool, device=device),
    )
