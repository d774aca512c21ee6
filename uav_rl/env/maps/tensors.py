"""Layouts as padded tensors: one batch of circles and rectangles, padding slots that never collide.

A padding slot is a zero-size obstacle. What marks it is its shape (radius 0; x_min = x_max), which no valid
obstacle has: :func:`uav_rl.env.geometry.real_circles` and :func:`~uav_rl.env.geometry.real_rectangles` are the
masks every test of the env applies, so padding never meets real geometry wherever a map lies. Its coordinates
(:data:`PAD_COORDINATE`) only keep the stored tensors (checkpoints, replays) as they were.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import torch

from uav_rl.env import geometry
from uav_rl.env.maps.spec import MapSpec

PAD_COORDINATE = 1.0e6
"""Where padding slots are parked, m (any value would do: the masks, not the place, make them absent)."""
PAD_THRESHOLD = PAD_COORDINATE / 2
"""Deprecated: "x_min >= this" told padding boxes apart before the masks, which is wrong for maps beyond
5e5 m; use :func:`uav_rl.env.geometry.real_rectangles`. Kept for the callers that have not moved yet."""


def obstacle_tensors(
    specs: list[MapSpec], *, max_circles: int | None = None, max_rectangles: int | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Stack layouts into padded ``circles [B, C, 3]`` and ``rectangles [B, R, 4]`` (C, R >= 1)."""
    num_c = max(1, max_circles or 0, *(len(s.circles) for s in specs))
    num_r = max(1, max_rectangles or 0, *(len(s.rectangles) for s in specs))
    circles = torch.tensor([[PAD_COORDINATE, PAD_COORDINATE, 0.0]]).repeat(len(specs), num_c, 1)
    rectangles = torch.tensor([[PAD_COORDINATE, PAD_COORDINATE, PAD_COORDINATE, PAD_COORDINATE]]).repeat(
        len(specs), num_r, 1
    )
    for b, spec in enumerate(specs):
        if spec.circles:
            circles[b, : len(spec.circles)] = torch.tensor(spec.circles, dtype=torch.float32)
        if spec.rectangles:
            rectangles[b, : len(spec.rectangles)] = torch.tensor(spec.rectangles, dtype=torch.float32)
    return circles, rectangles


class RandomLayouts(NamedTuple):
    """A batch of generated layouts as padded tensors."""

    goal: torch.Tensor  # [B, 2]
    circles: torch.Tensor  # [B, C, 3]
    rectangles: torch.Tensor  # [B, R, 4]


def grown_map(spec: MapSpec, uav_radius: float) -> MapSpec:
    """The map a body of ``uav_radius`` m meets as a point meets ``spec``: its static obstacles and bounds grown
    by :func:`uav_rl.env.geometry.grow` (in float64: the exact checks of a loaded map stay exact) and each patrol's
    radius grown; ``spec`` itself at 0. Its circles are ``spec``'s, then four corners per rectangle; its rectangles
    each of ``spec``'s grown along x, then each grown along y."""
    if uav_radius == 0:
        return spec
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    circles = torch.tensor(spec.circles, dtype=torch.float64).reshape(-1, 3)
    rectangles = torch.tensor(spec.rectangles, dtype=torch.float64).reshape(-1, 4)
    bounds = torch.tensor([x_lo, y_lo, x_hi, y_hi], dtype=torch.float64)
    circles, rectangles, bounds = geometry.grow(circles, rectangles, bounds, uav_radius)
    b = bounds.tolist()
    moving = tuple(dataclasses.replace(m, radius=m.radius + uav_radius) for m in spec.moving)
    return dataclasses.replace(spec, circles=tuple(tuple(c) for c in circles.tolist()),
                               rectangles=tuple(tuple(r) for r in rectangles.tolist()),
                               bounds=((b[0], b[2]), (b[1], b[3])), moving=moving)
