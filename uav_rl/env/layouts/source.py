"""The interface every layout source offers the env, and the world tensors of one map."""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDict

from uav_rl.env.config import EnvConfig, GeodesicConfig
from uav_rl.env.fields import GeodesicField, geodesic_field
from uav_rl.env.layouts.curriculum import Curriculum
from uav_rl.env.maps import MapSpec, obstacle_tensors
from uav_rl.env.moving import MovingTensors, moving_tensors
from uav_rl.env.step import World

WINDOW_PAD = 60.0
"""Free room, m, that a field window keeps on every side beyond where the obstacles may lie (a random layout's: the
start-goal box grown by ``random.margin``; a sensed fixed map's: its obstacles, start and goal): a 450 m random goal
gives a 690 m square, 69² cells at 10 m instead of the bounds' 110² (fast marching costs about the cells)."""


def world_tensordict(world: World) -> TensorDict:
    """A :class:`World` as the env's ``world`` entry (batch size = its leading dim)."""
    return TensorDict(world.to_dict(), batch_size=world.goal.shape[:1])


def world_of(spec: MapSpec, device: torch.device | str = "cpu") -> World:
    """The world of one map, leading dim 1."""
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    circles, rectangles = obstacle_tensors([spec])
    moving = MovingTensors(*(t.to(device) for t in moving_tensors([spec])))
    return World(circles.to(device), rectangles.to(device), torch.tensor([[x_lo, y_lo, x_hi, y_hi]], device=device),
                 torch.tensor([spec.goal], device=device), torch.full((1, 1), spec.goal_radius, device=device), moving)


class LayoutSource:
    """The worlds of a batch of ``num_envs`` episodes (base class: see :class:`FixedLayout`, :class:`RandomPool`)."""

    is_random: bool = False

    def __init__(self, spec: MapSpec, config: EnvConfig, num_envs: int, device: torch.device) -> None:
        self.spec, self.config, self.num_envs, self.device = spec, config, num_envs, device
        (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
        self.bounds = torch.tensor([[x_lo, y_lo, x_hi, y_hi]], device=device)
        self.goal_radius = torch.full((1, 1), spec.goal_radius, device=device)
        self.field: GeodesicField | None = None
        self.curriculum: Curriculum | None = None  # random maps only

    def blank(self) -> TensorDict:
        """A world batch of the right shapes (what specs are made from)."""
        raise NotImplementedError

    def reset(self, index: torch.Tensor, generator: torch.Generator) -> TensorDict:
        """The worlds of envs ``index`` for their next episode: ``[len(index)]`` rows."""
        raise NotImplementedError

    def worlds(self, index: torch.Tensor) -> World:
        """The worlds envs ``index`` fly now (leading dim 1 when every env flies the same)."""
        raise NotImplementedError

    def layout(self, index: int) -> MapSpec:
        """The map env ``index`` is flying (for plotting and planners)."""
        raise NotImplementedError

    def reseed(self) -> None:
        """Forget what the previous seed generated (a new seed draws a new sequence of worlds)."""

    def planning_field(self, geodesic: GeodesicConfig) -> GeodesicField:
        """A geodesic field of the worlds flown now for a planner (the refiner): random maps give their own
        (``field``, kept current as layouts change, whatever its settings); a fixed map marches one with
        ``geodesic`` (see :class:`FixedLayout`).

        Raises:
            ValueError: random layouts whose fields are not marched.
        """
        if self.field is None:
            raise ValueError(f"map {self.spec.name!r} has no geodesic field: its random layouts are marched only "
                             "for a policy that uses the field (env.observation=sensor_geodesic or "
                             "env.reward.shaping=geodesic)")
        return self.field

    @property
    def field_side(self) -> float | None:
        """Side of the square window each layout's field is marched on, m; None: the bounds."""
        return None

    def field_window(self, goal: torch.Tensor) -> tuple[torch.Tensor, float] | None:
        """The window of :func:`~uav_rl.env.fields.geodesic_field` for layouts with goals ``goal [B, 2]`` (None: the
        bounds)."""
        return None

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""

    def _field_of(self, goal: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> GeodesicField:
        # Static obstacles only: the field is the way around what stands still.
        return geodesic_field(circles, rectangles, goal, self.goal_radius, self.bounds, self.config.geodesic,
                              uav_radius=self.config.uav_radius)
