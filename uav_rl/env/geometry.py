"""Signed distances, swept segment tests and ray casts against circles and axis-aligned boxes.

Pure functions on tensors. Shapes: points ``[..., 2]``; circles ``[..., C, 3]`` as (x, y, r); rectangles
``[..., R, 4]`` as (x_min, y_min, x_max, y_max). Leading dims broadcast, so one layout can serve a whole
batch (``[1, C, 3]``) or each env can have its own (``[N, C, 3]``).

Absent obstacles (the padding of a batch whose layouts hold different counts) are told by their shape, not
by where they are: a circle with radius <= 0 or a box with x_min >= x_max or y_min >= y_max (a valid map has
neither, :func:`uav_rl.env.maps.validate_map`) is never hit, never seen by a ray and is infinitely far, wherever
its coordinates put it. So a real obstacle or UAV may stand on the padding's coordinates.
"""

from __future__ import annotations

import torch

# Replaces a zero direction component in the slab tests: a segment parallel to a slab then gets
# parameters of +-1e12 (inside the slab) or the same sign twice (outside), which is the right answer.
_PARALLEL_EPS = 1e-12


def real_circles(circles: torch.Tensor) -> torch.Tensor:
    """Which circles ``[..., C, 3]`` are obstacles, not padding: radius > 0, ``[..., C]`` bool."""
    return circles[..., 2] > 0


def real_rectangles(rectangles: torch.Tensor) -> torch.Tensor:
    """Which boxes ``[..., R, 4]`` are obstacles, not padding: x_min < x_max and y_min < y_max, ``[..., R]`` bool."""
    return (rectangles[..., 0] < rectangles[..., 2]) & (rectangles[..., 1] < rectangles[..., 3])


def circle_signed_distance(points: torch.Tensor, circles: torch.Tensor) -> torch.Tensor:
    """Distance from each point to each circle's surface, negative inside (inf for padding): ``[..., C]``."""
    # x and y as separate [..., C] tensors: reductions over a trailing dim of 2 are slow on CPU.
    dx = points[..., 0:1] - circles[..., 0]
    dy = points[..., 1:2] - circles[..., 1]
    # Padding as a radius of -inf (a where on the [..., C] radii, not on the distances): its distance is inf.
    return torch.sqrt(dx * dx + dy * dy) - torch.where(real_circles(circles), circles[..., 2], -torch.inf)


def rectangle_signed_distance(points: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Distance from each point to each rectangle's surface, negative inside (inf for padding): ``[..., R]``."""
    x, y = points[..., 0:1], points[..., 1:2]
    # Padding as a box at +inf on every side (a where on the boxes, not on the distances): its distance is inf.
    rectangles = torch.where(real_rectangles(rectangles).unsqueeze(-1), rectangles, torch.inf)
    # Per axis: positive outside the slab, negative inside (distance to the nearer face).
    qx = torch.maximum(rectangles[..., 0] - x, x - rectangles[..., 2])
    qy = torch.maximum(rectangles[..., 1] - y, y - rectangles[..., 3])
    ox, oy = qx.clamp(min=0), qy.clamp(min=0)
    return torch.sqrt(ox * ox + oy * oy) + torch.maximum(qx, qy).clamp(max=0)


def obstacle_distance(points: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Signed distance from each point to the nearest obstacle surface: ``[...]``."""
    return torch.minimum(
        circle_signed_distance(points, circles).amin(dim=-1),
        rectangle_signed_distance(points, rectangles).amin(dim=-1),
    )


def _segment_parameters(
    start: torch.Tensor, end: torch.Tensor, px: torch.Tensor, py: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Offsets from the closest point of each segment to points (px, py ``[..., K]``): (ex, ey)."""
    sx, sy = start[..., 0:1], start[..., 1:2]
    dx, dy = end[..., 0:1] - sx, end[..., 1:2] - sy
    fx, fy = px - sx, py - sy
    inverse_length_sq = (dx * dx + dy * dy).clamp(min=1e-12).reciprocal()
    t = ((fx * dx + fy * dy) * inverse_length_sq).clamp(0.0, 1.0)
    return fx - t * dx, fy - t * dy


def segment_point_distance(start: torch.Tensor, end: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
    """Distance from segments ``start -> end`` (``[..., 2]``) to points ``centres [..., K, 2]``: ``[..., K]``."""
    ex, ey = _segment_parameters(start, end, centres[..., 0], centres[..., 1])
    return torch.sqrt(ex * ex + ey * ey)


def segment_hits_circles(start: torch.Tensor, end: torch.Tensor, circles: torch.Tensor) -> torch.Tensor:
    """Whether each segment touches each closed disc (never a padding slot): ``[..., C]`` bool."""
    ex, ey = _segment_parameters(start, end, circles[..., 0], circles[..., 1])
    radius = circles[..., 2]
    # A squared reach of -1 for padding: no distance is within it. (A where on the [..., 1, C] radii, not on the
    # [..., S, C] result: the mask costs nothing in the step.)
    reach = torch.where(radius > 0, radius * radius, -1.0)
    return ex * ex + ey * ey <= reach


def _axis_interval(
    start: torch.Tensor, delta: torch.Tensor, low: torch.Tensor, high: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Parameters (t_in, t_out) where ``start + t * delta`` lies within [low, high] along one axis.

    A direction parallel to the slab (|delta| < eps) gives (-inf, inf) when the start lies within the
    closed slab and an empty interval otherwise: dividing by a tiny delta would get faces touched
    along their length wrong.
    """
    parallel = delta.abs() < _PARALLEL_EPS
    inverse = torch.where(parallel, 1.0, delta).reciprocal()
    t0, t1 = (low - start) * inverse, (high - start) * inverse
    inside = (start >= low) & (start <= high)
    big = torch.where(inside, float("inf"), float("-inf"))
    t_in = torch.where(parallel, -big, torch.minimum(t0, t1))
    t_out = torch.where(parallel, big, torch.maximum(t0, t1))
    return t_in, t_out


def _slab_interval(
    start: torch.Tensor, delta: torch.Tensor, rectangles: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """(t_enter, t_exit) of the line ``start + t * delta`` (``[..., 2]``) through boxes ``[..., R, 4]``."""
    x_in, x_out = _axis_interval(start[..., 0:1], delta[..., 0:1], rectangles[..., 0], rectangles[..., 2])
    y_in, y_out = _axis_interval(start[..., 1:2], delta[..., 1:2], rectangles[..., 1], rectangles[..., 3])
    return torch.maximum(x_in, y_in), torch.minimum(x_out, y_out)


def segment_hits_rectangles(start: torch.Tensor, end: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Whether each segment touches each closed box (Liang-Barsky slab test; never a padding slot): ``[..., R]`` bool."""
    t_enter, t_exit = _slab_interval(start, end - start, rectangles)
    return (t_enter.clamp(min=0.0) <= t_exit.clamp(max=1.0)) & real_rectangles(rectangles)


def ray_distances(
    origins: torch.Tensor,
    directions: torch.Tensor,
    circles: torch.Tensor,
    rectangles: torch.Tensor,
    bounds: torch.Tensor,
    max_range: float,
) -> torch.Tensor:
    """Distance along unit rays to the first circle, rectangle or bound, capped at ``max_range``.

    Args:
        origins: ``[N, 2]`` ray origins.
        directions: ``[N, K, 2]`` unit directions.
        circles: ``[N or 1, C, 3]``.
        rectangles: ``[N or 1, R, 4]``.
        bounds: ``[N or 1, 4]`` as (x_lo, y_lo, x_hi, y_hi); a ray from inside meets them from within.
        max_range: sensor reach, m.

    Returns:
        ``[N, K]`` distances; 0 for a ray starting inside an obstacle.
    """
    ox, oy = origins[..., 0:1, None], origins[..., 1:2, None]  # [N, 1, 1]
    ux, uy = directions[..., 0:1], directions[..., 1:2]  # [N, K, 1]
    inf = torch.tensor(float("inf"), device=origins.device, dtype=origins.dtype)

    # Circles: |o + t u - c|^2 = r^2, the smaller root if it is ahead; 0 from inside.
    fx = ox - circles[..., None, :, 0]  # [N, 1, C]
    fy = oy - circles[..., None, :, 1]
    radius = circles[..., None, :, 2]
    b = fx * ux + fy * uy  # [N, K, C]
    # [N, 1, C]; inf for padding, so that neither "inside" (c <= 0) nor a root (disc >= 0) can hold for it.
    c = torch.where(radius > 0, fx * fx + fy * fy - radius * radius, torch.inf)
    disc = b * b - c
    root = -b - disc.clamp(min=0).sqrt()
    t_circle = torch.where(c <= 0, 0.0, torch.where((disc >= 0) & (root >= 0), root, inf)).amin(-1)

    # Rectangles: slab test on the half-line.
    t_enter, t_exit = _slab_interval(origins.unsqueeze(-2), directions, rectangles.unsqueeze(-3))
    hit = (t_enter <= t_exit) & (t_exit >= 0) & real_rectangles(rectangles).unsqueeze(-2)
    t_rect = torch.where(hit, t_enter.clamp(min=0), inf).amin(-1)

    # Bounds, from inside: the wall each axis moves towards; an axis the ray is parallel to never ends it.
    t_axes = []
    for axis, (o, u) in enumerate(((ox[..., 0], ux[..., 0]), (oy[..., 0], uy[..., 0]))):
        wall = torch.where(u > 0, bounds[..., axis + 2 : axis + 3], bounds[..., axis : axis + 1])
        t_axes.append(torch.where(u.abs() < _PARALLEL_EPS, inf, ((wall - o) / u).clamp(min=0)))
    t_bounds = torch.minimum(t_axes[0], t_axes[1])

    return torch.minimum(torch.minimum(t_circle, t_rect), t_bounds).clamp(max=max_range)


def grow(circles: torch.Tensor, rectangles: torch.Tensor, bounds: torch.Tensor,
         radius: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The obstacles and bounds a UAV of body ``radius`` m meets, as a point meets these (the Minkowski sum of each
    obstacle and the disc of ``radius``; the bounds shrunk by it): ``(circles, rectangles, bounds)``.

    A circle (x, y, r) becomes (x, y, r + radius); a box becomes the exact rounded box, as shapes every test here
    handles: the box grown by ``radius`` along x only and along y only (``[..., 2R, 4]``: all the x-grown boxes,
    then all the y-grown ones) and a circle of ``radius`` on each corner (``[..., C + 4R, 3]``: the circles, then the
    corners of box 0 ... R-1, four each). Padding stays padding (radius 0; a degenerate box and zero-radius corners).
    ``radius == 0`` returns the inputs themselves (the point UAV of the paper, bit for bit).
    """
    if radius == 0:
        return circles, rectangles, bounds
    grown_circles = torch.cat([circles[..., :2], grow_radii(circles[..., 2], radius).unsqueeze(-1)], dim=-1)
    real_r = real_rectangles(rectangles).unsqueeze(-1)
    x0, y0, x1, y1 = rectangles.unbind(-1)
    wide = torch.where(real_r, torch.stack([x0 - radius, y0, x1 + radius, y1], -1), rectangles)
    tall = torch.where(real_r, torch.stack([x0, y0 - radius, x1, y1 + radius], -1), rectangles)
    corner_radius = real_r.squeeze(-1).to(rectangles.dtype) * radius
    corners = torch.stack([torch.stack([x, y, corner_radius], -1) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))],
                          dim=-2)  # [..., R, 4, 3]
    corners = corners.flatten(-3, -2)
    lead = (grown_circles[..., :1, :1] + corners[..., :1, :1]).shape[:-2]  # the leading dims both broadcast to
    grown_circles = torch.cat([grown_circles.expand(*lead, -1, 3), corners.expand(*lead, -1, 3)], dim=-2)
    shrink = torch.tensor([radius, radius, -radius, -radius], dtype=bounds.dtype, device=bounds.device)
    return grown_circles, torch.cat([wide, tall], dim=-2), bounds + shrink


def grow_radii(radii: torch.Tensor, radius: float) -> torch.Tensor:
    """Circle radii grown by a body of ``radius`` m (:func:`grow`; the patrols' too), padding (radius <= 0) kept."""
    return torch.where(radii > 0, radii + radius, radii)


def segment_circle_distance(start: torch.Tensor, end: torch.Tensor, circles: torch.Tensor) -> torch.Tensor:
    """Distance from each segment to each circle's surface (negative: the segment passes within the disc; inf for
    padding): ``[..., C]``."""
    ex, ey = _segment_parameters(start, end, circles[..., 0], circles[..., 1])
    radius = circles[..., 2]
    return torch.sqrt(ex * ex + ey * ey) - torch.where(radius > 0, radius, -torch.inf)


def segment_rectangle_distance(start: torch.Tensor, end: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Distance from each segment to each closed box (0 where they meet; inf for padding): ``[..., R]``.

    Exact: two disjoint convex polygons are nearest at a vertex of one and a point of the other, so the distance is
    the least of the segment's ends to the box and the box's corners to the segment.
    """
    ends = torch.stack([start, end], dim=-2)  # [..., 2, 2]
    to_ends = rectangle_signed_distance(ends, rectangles.unsqueeze(-3)).clamp(min=0).amin(-2)  # [..., R]
    x0, y0, x1, y1 = rectangles.unbind(-1)
    corner_x = torch.stack([x0, x1, x1, x0], dim=-1)  # [..., R, 4]
    corner_y = torch.stack([y0, y0, y1, y1], dim=-1)
    ex, ey = _segment_parameters(start.unsqueeze(-2), end.unsqueeze(-2), corner_x, corner_y)
    to_corners = torch.sqrt(ex * ex + ey * ey).amin(-1)
    apart = torch.where(real_rectangles(rectangles), torch.minimum(to_ends, to_corners), torch.inf)
    return torch.where(segment_hits_rectangles(start, end, rectangles), 0.0, apart)


def segment_circle_entry(start: torch.Tensor, end: torch.Tensor, centre: torch.Tensor,
                         radius: torch.Tensor) -> torch.Tensor:
    """Where along each segment ``start -> end`` (``[..., 2]``) it first enters the closed disc ``centre [..., 2]``,
    ``radius [..., 1]``: the parameter t in [0, 1] of the first root of |start + t (end - start) - centre| = radius,
    ``[..., 1]`` (0 for a start inside; 1 for a segment that misses it)."""
    d = end - start
    f = start - centre
    a = (d * d).sum(-1, keepdim=True).clamp(min=1e-12)
    b = (f * d).sum(-1, keepdim=True)
    c = (f * f).sum(-1, keepdim=True) - radius * radius
    root = (-b - (b * b - a * c).clamp(min=0).sqrt()) / a
    return torch.where(c <= 0, 0.0, root.clamp(0.0, 1.0))
