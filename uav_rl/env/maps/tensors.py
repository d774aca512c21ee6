"""Layouts as padded tensors: one batch of circles and rectangles, padding slots that never collide."""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env.maps.spec import MapSpec

# Padding for per-env obstacle tensors: a zero-size obstacle far outside any map, so padded slots need no
# mask in the hot path (they never collide, never intersect a ray, never count as nearest).
PAD_COORDINATE = 1.0e6
# A rectangle whose x_min is at or beyond this is a padding slot (real maps stay far below it).
PAD_THRESHOLD = PAD_COORDINATE / 2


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
