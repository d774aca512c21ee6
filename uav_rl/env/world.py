"""The world of a batch of episodes as tensors: its obstacles, bounds, goal and patrols, where they are at a time,
and the world a body meets (the obstacles grown by its radius)."""

from __future__ import annotations

from typing import NamedTuple

import torch
from tensordict import TensorDictBase

from uav_rl.env import geometry
from uav_rl.env.moving import MovingTensors, centres_at

NO_SEPARATION = float("inf")
"""``moving_separation`` of a step with no moving obstacle in the world."""


class World(NamedTuple):
    """The world of a batch of episodes: the env's ``world`` entry; leading dim N (or 1, shared by all)."""

    circles: torch.Tensor  # [N, C, 3]
    rectangles: torch.Tensor  # [N, R, 4]
    bounds: torch.Tensor  # [N, 4] as (x_lo, y_lo, x_hi, y_hi)
    goal: torch.Tensor  # [N, 2]
    goal_radius: torch.Tensor  # [N, 1]
    moving: MovingTensors  # M patrols per world (M = 0: static)

    @classmethod
    def from_tensordict(cls, td: TensorDictBase) -> World:
        """Read the ``world`` sub-tensordict (the leaves :meth:`to_dict` writes)."""
        goal = td.get("goal")
        moving = td.get("moving", None)
        patrols = empty_moving(goal) if moving is None else MovingTensors(*(moving.get(k) for k in MovingTensors._fields))
        return cls(td.get("circles"), td.get("rectangles"), td.get("bounds"), goal, td.get("goal_radius"), patrols)

    def grown(self, radius: float) -> World:
        """The world a body of ``radius`` m meets as a point meets this one (:func:`~uav_rl.env.geometry.grow`: the
        obstacles grown, the bounds shrunk, each patrol's radius grown); itself at 0."""
        if radius == 0:
            return self
        circles, rectangles, bounds = geometry.grow(self.circles, self.rectangles, self.bounds, radius)
        moving = self.moving._replace(radius=geometry.grow_radii(self.moving.radius, radius))
        return self._replace(circles=circles, rectangles=rectangles, bounds=bounds, moving=moving)

    def to_dict(self) -> dict[str, torch.Tensor | dict[str, torch.Tensor]]:
        """The leaves of the ``world`` entry; a static world has no ``moving`` entry (fewer leaves to carry)."""
        static = {name: getattr(self, name) for name in ("circles", "rectangles", "bounds", "goal", "goal_radius")}
        return {**static, "moving": self.moving._asdict()} if self.moving.slots else static


def empty_moving(like: torch.Tensor) -> MovingTensors:
    """No patrols, for worlds of ``like.shape[0]`` (leading dim of ``like``)."""
    n = like.shape[0]
    zeros = like.new_zeros(n, 0)
    return MovingTensors(zeros, zeros, zeros, zeros, like.new_zeros(n, 0, 1, 6),
                         torch.zeros(n, 0, dtype=torch.bool, device=like.device))


class Obstacles(NamedTuple):
    """The obstacles of a :class:`World` frozen at one time (:func:`advance_world`)."""

    circles: torch.Tensor  # [N, C + M, 3]: the static circles, then the moving ones where they are
    rectangles: torch.Tensor  # [N, R, 4]
    moving_centres: torch.Tensor  # [N, M, 2]
    moving_velocities: torch.Tensor  # [N, M, 2], m/s


def advance_world(world: World, t: torch.Tensor) -> Obstacles:
    """Where every obstacle is at times ``t [N, 1]`` (s): the static world itself when nothing moves."""
    if world.moving.slots == 0:
        empty = world.circles.new_zeros(world.circles.shape[0], 0, 2)
        return Obstacles(world.circles, world.rectangles, empty, empty)
    centres, velocities = centres_at(world.moving, t)
    moving = torch.cat([centres, world.moving.radius.unsqueeze(-1).expand(*centres.shape[:2], 1)], dim=-1)
    circles = torch.cat([world.circles.expand(moving.shape[0], -1, -1), moving], dim=1)
    return Obstacles(circles, world.rectangles, centres, velocities)
