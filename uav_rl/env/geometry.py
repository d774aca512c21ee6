"""Signed distances, swept segment tests and ray casts against circles and axis-aligned boxes.

Pure functions on tensors. Shapes: points ``[..., 2]``; circles ``[..., C, 3]`` as (x, y, r); rectangles
``[..., R, 4]`` as (x_min, y_min, x_max, y_max). Leading dims broadcast, so one layout can serve a whole
batch (``[1, C, 3]``) or each env can have its own (``[N, C, 3]``).
"""

from __future__ import annotations

import torch

# Replaces a zero direction component in the slab tests: a segment parallel to a slab then gets
# parameters of +-1e12 (inside the slab) or the same sign twice (outside), which is the right answer.
_PARALLEL_EPS = 1e-12


def circle_signed_distance(points: torch.Tensor, circles: torch.Tensor) -> torch.Tensor:
    """Distance from each point to each circle's surface, negative inside: ``[..., C]``."""
    offset = points.unsqueeze(-2) - circles[..., :2]
    return torch.linalg.vector_norm(offset, dim=-1) - circles[..., 2]


def rectangle_signed_distance(points: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Distance from each point to each rectangle's surface, negative inside: ``[..., R]``."""
    centre = (rectangles[..., :2] + rectangles[..., 2:]) / 2
    half = (rectangles[..., 2:] - rectangles[..., :2]) / 2
    q = (points.unsqueeze(-2) - centre).abs() - half
    outside = torch.linalg.vector_norm(q.clamp(min=0), dim=-1)
    inside = q.amax(dim=-1).clamp(max=0)
    return outside + inside


def obstacle_distance(points: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Signed distance from each point to the nearest obstacle surface: ``[...]``."""
    return torch.minimum(
        circle_signed_distance(points, circles).amin(dim=-1),
        rectangle_signed_distance(points, rectangles).amin(dim=-1),
    )


def segment_point_distance(start: torch.Tensor, end: torch.Tensor, centres: torch.Tensor) -> torch.Tensor:
    """Distance from segments ``start -> end`` (``[..., 2]``) to points ``centres [..., K, 2]``: ``[..., K]``."""
    direction = (end - start).unsqueeze(-2)
    to_centre = centres - start.unsqueeze(-2)
    length_sq = (direction * direction).sum(-1).clamp(min=1e-12)
    t = ((to_centre * direction).sum(-1) / length_sq).clamp(0.0, 1.0)
    closest = direction * t.unsqueeze(-1)
    return torch.linalg.vector_norm(to_centre - closest, dim=-1)


def segment_hits_circles(start: torch.Tensor, end: torch.Tensor, circles: torch.Tensor) -> torch.Tensor:
    """Whether each segment touches each closed disc: ``[..., C]`` bool."""
    return segment_point_distance(start, end, circles[..., :2]) <= circles[..., 2]


def segment_hits_rectangles(start: torch.Tensor, end: torch.Tensor, rectangles: torch.Tensor) -> torch.Tensor:
    """Whether each segment touches each closed box (Liang-Barsky slab test): ``[..., R]`` bool."""
    t_near, t_far = _slab_interval(start.unsqueeze(-2), (end - start).unsqueeze(-2), rectangles)
    return t_near.clamp(min=0.0) <= t_far.clamp(max=1.0)


def _slab_interval(
    origin: torch.Tensor, direction: torch.Tensor, rectangles: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Parameters where the line ``origin + t * direction`` enters and leaves each closed box: ``[..., R]`` each.

    A direction component parallel to a slab (below ``_PARALLEL_EPS``) puts the line inside that slab for
    every t when the origin lies within it, faces included, and for no t otherwise. (Dividing by a tiny
    positive stand-in instead gets an origin exactly on the upper face wrong: 0 / eps = 0 ends the slab.)
    """
    low, high = rectangles[..., :2], rectangles[..., 2:]
    parallel = direction.abs() < _PARALLEL_EPS
    safe = torch.where(parallel, 1.0, direction)
    t_low, t_high = (low - origin) / safe, (high - origin) / safe
    within = (origin >= low) & (origin <= high)
    t_near = torch.where(parallel, torch.where(within, -torch.inf, torch.inf), torch.minimum(t_low, t_high))
    t_far = torch.where(parallel, torch.where(within, torch.inf, -torch.inf), torch.maximum(t_low, t_high))
    return t_near.amax(dim=-1), t_far.amin(dim=-1)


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
    origin = origins.unsqueeze(-2)  # [N, 1, 2]
    # Circles: |o + t u - c|^2 = r^2, the smaller root if it is ahead; 0 from inside.
    to_origin = origin.unsqueeze(-2) - circles[..., :2].unsqueeze(-3)  # [N, 1|K, C, 2] -> broadcast with u
    u = directions.unsqueeze(-2)  # [N, K, 1, 2]
    b = (to_origin * u).sum(-1)  # [N, K, C]
    c = (to_origin * to_origin).sum(-1) - circles[..., 2].unsqueeze(-2) ** 2
    disc = b * b - c
    root = -b - disc.clamp(min=0).sqrt()
    inf = torch.tensor(float("inf"), device=origins.device, dtype=origins.dtype)
    t_circle = torch.where(c <= 0, 0.0, torch.where((disc >= 0) & (root >= 0), root, inf)).amin(-1)

    # Rectangles: slab test on the half-line.
    t_enter, t_exit = _slab_interval(origin.unsqueeze(-2), directions.unsqueeze(-2), rectangles.unsqueeze(-3))
    hit = (t_enter <= t_exit) & (t_exit >= 0)
    t_rect = torch.where(hit, t_enter.clamp(min=0), inf).amin(-1)

    # Bounds, from inside: the nearer wall along each axis the ray moves towards.
    safe_u = torch.where(directions.abs() < _PARALLEL_EPS, _PARALLEL_EPS, directions).unsqueeze(-2)  # [N, K, 1, 2]
    wall = torch.where(safe_u.squeeze(-2) > 0, bounds[..., 2:].unsqueeze(-2), bounds[..., :2].unsqueeze(-2))
    t_bounds = ((wall - origin) / safe_u.squeeze(-2)).clamp(min=0).amin(-1)

    return torch.minimum(torch.minimum(t_circle, t_rect), t_bounds).clamp(max=max_range)
