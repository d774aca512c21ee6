"""The env's side of ``map_knowledge=sensed``: the known maps in the tensordict, and the fields marched from them.

:class:`KnownMap` is what :class:`~uav_rl.env.UAVEnv` holds when the UAV knows only what it has sensed
(``uav_rl.env.sensing`` has the pure functions). Per env, the tensordict carries:

- ``known_obstacles [N, C + R]``: the obstacles known before the flight (drawn at reset);
- ``known_cells [N, X, Y]``: the known-occupancy grid (cells where a mapping beam ended on an unknown obstacle);
- ``seen_obstacles [N, C + R]``: obstacles known, a priori or by some beam (for the share of the map discovered);
- ``field_stale [N, 1]``: a newly known cell lies on a near-shortest way of the field, which waits for its refresh;
- ``field_age [N, 1]``: decisions since the env's field was last marched.

The field of each env (``[N, X, Y]``, too large to carry per decision) is held here, like the layout source holds a
full map's, and saved in ``state_dict`` for an exact resume. It is marched from :func:`~uav_rl.env.sensing.known_world`
at reset and whenever it is stale and at least ``sensing.refresh`` decisions old, on the true map's lattice (a random
layout's window).
"""

from __future__ import annotations

from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Unbounded

from uav_rl.env import sensing
from uav_rl.env.config import EnvConfig
from uav_rl.env.fields import GeodesicField
from uav_rl.env.known_fields import KnownFields
from uav_rl.env.layouts import LayoutSource
from uav_rl.env.moving import MovingTensors
from uav_rl.env.world import World

KNOWN_KEYS = ("known_obstacles", "known_cells", "seen_obstacles", "field_stale", "field_age")


def world_rows(world: World, rows: torch.Tensor) -> World:
    """Rows ``rows`` of a batch's world (a world shared by the batch, leading dim 1, is expanded to them)."""
    def take(t: torch.Tensor) -> torch.Tensor:
        return t[rows] if t.shape[0] > 1 else t.expand(rows.numel(), *t.shape[1:])
    return World(take(world.circles), take(world.rectangles), take(world.bounds), take(world.goal),
                 take(world.goal_radius), MovingTensors(*(take(t) for t in world.moving)))


def planning_world(td: TensorDictBase, config: EnvConfig, *, decisions: int | None = None) -> World:
    """The world a planner on board may use (the shield, the refiner): the true ``world`` of a full map; the known
    map (:func:`~uav_rl.env.sensing.known_world`, unknown cells free) of a sensed one. ``decisions``: how many the
    planner's rollouts fly; the known obstacles and cells beyond their reach (``decisions x speed x dt`` plus the
    body and a metre) are left out, which changes no answer and spares most of the swept tests."""
    world = World.from_tensordict(td.get("world"))
    if not config.sensed:
        return world
    grid = sensing.known_grid(world.bounds[:1], config.sensing_resolution)
    near = None
    if decisions is not None:
        near = (td.get("position"), decisions * config.speed * config.dt + config.uav_radius + 1.0)
    return sensing.known_world(world, td.get("known_obstacles"), td.get("known_cells"), grid, near=near)


class KnownMap:
    """The known maps of ``num_envs`` episodes and their fields (see the module docstring).

    Raises:
        ValueError: a known-occupancy grid of more than ``geodesic.max_cells`` cells.
    """

    def __init__(self, config: EnvConfig, source: LayoutSource, num_envs: int, device: torch.device) -> None:
        self.config, self.source, self.num_envs, self.device = config, source, num_envs, device
        self.grid = sensing.known_grid(source.bounds, config.sensing_resolution)
        cells = self.grid.shape[0] * self.grid.shape[1]
        if cells > config.geodesic.max_cells:
            raise ValueError(f"sensing.resolution={config.sensing_resolution!r}: the known-occupancy grid would have "
                             f"{self.grid.shape[0]} x {self.grid.shape[1]} cells, more than geodesic.max_cells="
                             f"{config.geodesic.max_cells}; raise sensing.resolution")
        self.slots = sensing.obstacle_slots(World.from_tensordict(source.blank()))
        self.fields = KnownFields(config, source, self.grid, num_envs, device) if config.needs_field else None

    @property
    def field(self) -> GeodesicField | None:
        """Each env's field (None: the env observes none)."""
        return None if self.fields is None else self.fields.field

    def specs(self) -> dict[str, Any]:
        """The observation-spec entries of the keys above."""
        n, dev = self.num_envs, self.device
        flags = {"n": 2, "dtype": torch.bool, "device": dev}
        return {
            "known_obstacles": Categorical(shape=(n, self.slots), **flags),
            "known_cells": Categorical(shape=(n, *self.grid.shape), **flags),
            "seen_obstacles": Categorical(shape=(n, self.slots), **flags),
            "field_stale": Categorical(shape=(n, 1), **flags),
            "field_age": Unbounded((n, 1), dtype=torch.int64, device=dev),
        }

    def reset(self, rows: torch.Tensor, world: World, position: torch.Tensor, heading: torch.Tensor,
              generator: torch.Generator) -> dict[str, torch.Tensor]:
        """The entries of envs ``rows`` starting an episode in ``world`` (their rows) at ``position``, ``heading``
        (their rows): the prior drawn, the first scan marked, the field marched. Full-size ``[N, ...]`` tensors whose
        other rows are zeros (TorchRL keeps the other envs' own)."""
        n, count, sensed = self.num_envs, rows.numel(), self.config.sensing
        known = sensing.draw_prior(world, count, sensed.prior, generator, prior_max=sensed.prior_max)
        cells = torch.zeros(count, *self.grid.shape, dtype=torch.bool, device=self.device)
        found = sensing.scan(position, heading, world, known, sensed)
        cells, _ = sensing.mark(cells, found, heading, self.grid, rays=sensed.rays)
        if self.fields is not None:
            self.fields.forget(rows)  # a new episode: a new grid, goal and prior
        self._march(rows, world, known, cells)

        def full(part: torch.Tensor) -> torch.Tensor:
            return part.new_zeros(n, *part.shape[1:]).index_copy_(0, rows, part)

        zeros = torch.zeros(count, 1, dtype=torch.bool, device=self.device)
        return {"known_obstacles": full(known), "known_cells": full(cells), "seen_obstacles": full(known | found.seen),
                "field_stale": full(zeros), "field_age": full(zeros.long())}

    def step(self, td: TensorDictBase, world: World, position: torch.Tensor,
             heading: torch.Tensor) -> tuple[dict[str, torch.Tensor], torch.Tensor]:
        """After a decision flown to ``position``, ``heading``: the scan marked, the stale fields that are due marched.
        Returns the entries for ``next`` and the envs whose field was marched (their observation is to be remade)."""
        sensed = self.config.sensing
        known = td.get("known_obstacles")
        found = sensing.scan(position, heading, world, known, sensed)
        cells, newly = sensing.mark(td.get("known_cells"), found, heading, self.grid, rays=sensed.rays)
        stale = td.get("field_stale")
        if self.field is not None:
            stale = stale | sensing.stale(self.field, position, found.ends, newly, slack=sensed.refresh_slack,
                                          cap=self.config.geodesic.cap).unsqueeze(-1)
        age = td.get("field_age") + 1
        due = (stale & (age >= sensed.refresh)).squeeze(-1)
        done = td.get("done", None)
        if done is not None:  # an env whose episode is over (an evaluation steps it on) needs no field
            due &= ~done.squeeze(-1)
        rows = due.nonzero().squeeze(-1)
        if rows.numel():
            self._march(rows, world_rows(world, rows), known[rows], cells[rows])
            stale, age = stale & ~due.unsqueeze(-1), torch.where(due.unsqueeze(-1), 0, age)
        entries = {"known_obstacles": known, "known_cells": cells, "seen_obstacles": td.get("seen_obstacles") | found.seen,
                   "field_stale": stale, "field_age": age}
        return entries, rows

    def _march(self, rows: torch.Tensor, world: World, known: torch.Tensor, cells: torch.Tensor) -> None:
        """March the fields of envs ``rows`` from their known maps (``world``, ``known``, ``cells``: their rows)."""
        if self.fields is not None and rows.numel():
            self.fields.march(rows, world, known, cells)

    def state_dict(self) -> dict[str, Any]:
        """The fields (the known maps themselves travel in the tensordict)."""
        return {} if self.fields is None else self.fields.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if self.fields is not None and state:
            self.fields.load_state_dict(state)
