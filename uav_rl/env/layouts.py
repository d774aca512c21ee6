"""Where each episode's world comes from: one fixed map, or a pool of generated ones.

A :class:`LayoutSource` hands out the ``world`` rows of the envs being reset (as a TensorDict the env
writes into its output), keeps the geodesic field of every env's world when the config needs one (a cache
of the world, too large for the tensordict), and saves and restores everything it owns for an exact resume.
"""

from __future__ import annotations

import math
from typing import Any

import torch
from tensordict import TensorDict

from uav_rl.env.config import EnvConfig
from uav_rl.env.fields import GeodesicField, geodesic_field, grid_shape
from uav_rl.env.generator import random_layouts, random_patrols
from uav_rl.env.maps import PAD_THRESHOLD, MapError, MapSpec, obstacle_tensors
from uav_rl.env.moving import MovingTensors, moving_specs, moving_tensors, shortest_segment
from uav_rl.env.step import World

WINDOW_PAD = 60.0
"""Free room, m, beyond the region where the generator places obstacles (the start-goal box grown by
``random.margin``) that a random layout's field window keeps on every side: a 450 m goal gives a 690 m square,
69² cells at 10 m instead of the bounds' 110² (fast marching costs about the cells)."""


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

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`."""

    def _field_of(self, goal: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> GeodesicField:
        # Static obstacles only: the field is the way around what stands still.
        return geodesic_field(circles, rectangles, goal, self.goal_radius, self.bounds, self.config.geodesic)


class FixedLayout(LayoutSource):
    """One map for every episode: its world is built once and broadcast over the batch."""

    def __init__(self, spec: MapSpec, config: EnvConfig, num_envs: int, device: torch.device) -> None:
        super().__init__(spec, config, num_envs, device)
        world = world_of(spec, device)
        _check_turns(world.moving, config, spec.name)
        self._world = world_tensordict(world)
        self._batch = self._world.expand(num_envs).clone()
        if config.needs_field:
            self.field = self._field_of(world.goal, world.circles, world.rectangles)

    def blank(self) -> TensorDict:
        # Materialised once: elementwise ops on stride-0 (expanded) inputs take a slow path on CPU (one
        # comparison took 215 µs per call on an expanded N = 1024 world); the world of a fixed map never
        # changes, so every reset can share it.
        return self._batch

    def reset(self, index: torch.Tensor, generator: torch.Generator) -> TensorDict:
        return self._world.expand(index.numel())  # (the env does not call it: nothing changes)

    def worlds(self, index: torch.Tensor) -> World:
        return World.from_tensordict(self._world)

    def layout(self, index: int) -> MapSpec:
        return self.spec


class RandomPool(LayoutSource):
    """A new generated map for every episode, drawn from a pool made ``random.batch`` maps at a time.

    The flood-fill reachability check costs about the same for one layout as for a thousand (its loop is
    over grid steps, not maps), so layouts are generated in batches; none is reused. The source also keeps
    the static part of the worlds in flight, from which their fields are recomputed after a restore.
    """

    is_random = True

    def __init__(self, spec: MapSpec, config: EnvConfig, num_envs: int, device: torch.device) -> None:
        super().__init__(spec, config, num_envs, device)
        self._pool: TensorDict | None = None  # unused worlds, in order
        self._pool_fields: GeodesicField | None = None  # [pool, X, Y] and their origins [pool, 2]
        self._pool_next = 0
        self._in_flight = self._empty(num_envs)  # the worlds last handed to each env
        random = config.random
        side = random.goal_distance[1] + 2 * (random.margin + WINDOW_PAD)
        (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
        self._window_side = side if config.geodesic.window and side < min(x_hi - x_lo, y_hi - y_lo) else None
        if config.needs_field:
            resolution = config.geodesic.resolution
            shape = (grid_shape(self.bounds, resolution) if self._window_side is None
                     else (math.ceil(self._window_side / resolution),) * 2)
            self.field = GeodesicField(torch.full((num_envs, *shape), math.inf, device=device),
                                       self.bounds[:, :2].repeat(num_envs, 1), resolution)

    def _field_of(self, goal: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> GeodesicField:
        """Each layout's field on a window around its start and goal (``WINDOW_PAD``), not the whole bounds."""
        window = None
        if self._window_side is not None:
            start = torch.tensor([self.spec.start], dtype=goal.dtype, device=goal.device)
            window = ((start + goal) / 2, self._window_side)
        return geodesic_field(circles, rectangles, goal, self.goal_radius, self.bounds, self.config.geodesic,
                              window=window)

    def _empty(self, count: int) -> TensorDict:
        random, dev = self.config.random, self.device
        circles, rectangles = obstacle_tensors([self.spec] * count, max_circles=random.circle_slots,
                                               max_rectangles=random.rectangle_slots)
        moving = MovingTensors(*(t.to(dev) for t in moving_tensors([self.spec] * count, slots=random.moving_slots,
                                                                  segments=2)))
        world = World(circles.to(dev), rectangles.to(dev), self.bounds.repeat(count, 1),
                      torch.zeros(count, 2, device=dev), self.goal_radius.repeat(count, 1), moving)
        return world_tensordict(world)

    def blank(self) -> TensorDict:
        return self._in_flight.clone()

    def reset(self, index: torch.Tensor, generator: torch.Generator) -> TensorDict:
        count = index.numel()
        if self._pool is None or self._pool.shape[0] - self._pool_next < count:
            fresh, fresh_fields = self._generate(max(count, self.config.random.batch), generator)
            if self._pool is not None:  # keep the unused rest, in order
                rest = slice(self._pool_next, None)
                fresh = TensorDict.cat([self._pool[rest], fresh])
                if fresh_fields is not None and self._pool_fields is not None:
                    kept = self._pool_fields
                    fresh_fields = fresh_fields._replace(distance=torch.cat([kept.distance[rest], fresh_fields.distance]),
                                                         origin=torch.cat([kept.origin[rest], fresh_fields.origin]))
            self._pool, self._pool_fields, self._pool_next = fresh, fresh_fields, 0
        taken = slice(self._pool_next, self._pool_next + count)
        self._pool_next += count
        rows = self._pool[taken]
        self._in_flight[index] = rows
        if self.field is not None and self._pool_fields is not None:
            self.field.distance[index] = self._pool_fields.distance[taken]
            self.field.origin[index] = self._pool_fields.origin[taken]
        return rows

    def _generate(self, count: int, generator: torch.Generator) -> tuple[TensorDict, GeodesicField | None]:
        spec, random, dev = self.spec, self.config.random, self.device
        layouts = random_layouts(count, random, generator=generator, start=spec.start, bounds=spec.bounds, device=dev)
        worlds = self._empty(count)
        worlds["goal"], worlds["circles"], worlds["rectangles"] = layouts.goal, layouts.circles, layouts.rectangles
        if random.moving_slots:
            patrols = random_patrols(layouts.goal, spec.goal_radius, random, generator=generator, start=spec.start,
                                     bounds=spec.bounds)
            worlds["moving"] = TensorDict(patrols._asdict(), batch_size=[count])
        fields = None
        if self.config.needs_field:
            fields = self._field_of(layouts.goal, layouts.circles, layouts.rectangles)
        return worlds, fields

    def worlds(self, index: torch.Tensor) -> World:
        return World.from_tensordict(self._in_flight[index])

    def reseed(self) -> None:
        self._pool, self._pool_fields, self._pool_next = None, None, 0

    def layout(self, index: int) -> MapSpec:
        row = World.from_tensordict(self._in_flight)
        circles = [tuple(c) for c in row.circles[index].tolist() if c[2] > 0]
        rectangles = [tuple(r) for r in row.rectangles[index].tolist() if r[0] < PAD_THRESHOLD]
        return MapSpec(
            start=self.spec.start,
            goal=tuple(row.goal[index].tolist()),
            goal_radius=self.spec.goal_radius,
            bounds=self.spec.bounds,
            circles=tuple(circles),
            rectangles=tuple(rectangles),
            name=f"random[{index}]",
            moving=moving_specs(row.moving, index),
        )

    def state_dict(self) -> dict[str, Any]:
        """The worlds in flight and the unused pool, as plain nested dicts of tensors (fields are recomputed)."""
        return {
            "in_flight": self._in_flight.to_dict(),
            "pool": None if self._pool is None else self._pool.to_dict(),
            "pool_next": self._pool_next,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._in_flight = TensorDict(state["in_flight"], batch_size=[self.num_envs]).to(self.device)
        pool = state["pool"]
        self._pool = None if pool is None else TensorDict(pool, batch_size=pool["goal"].shape[:1]).to(self.device)
        self._pool_next = state["pool_next"]
        if self.field is not None:  # fields are a function of the worlds: recomputed, not stored
            world = World.from_tensordict(self._in_flight)
            self.field = self._field_of(world.goal, world.circles, world.rectangles)
            if self._pool is not None:
                pool_world = World.from_tensordict(self._pool)
                self._pool_fields = self._field_of(pool_world.goal, pool_world.circles, pool_world.rectangles)


def layout_source(map: MapSpec | str, config: EnvConfig, num_envs: int, device: torch.device) -> LayoutSource:
    """The source for a loaded map (:func:`uav_rl.env.maps.load_map`'s result)."""
    if map == "random":
        return RandomPool(MapSpec(name="random"), config, num_envs, device)
    assert isinstance(map, MapSpec)
    return FixedLayout(map, config, num_envs, device)


def _check_turns(moving: MovingTensors, config: EnvConfig, name: str) -> None:
    """Each patrol may turn at most once per collision chord: its segments must outlast a chord."""
    if moving.slots == 0:
        return
    chord = moving.speed * (config.dt / config.collision_substeps)  # [1, M] m per chord
    shortest = shortest_segment(moving)
    short = (chord > shortest).nonzero().tolist()
    if short:
        _, m = short[0]
        raise MapError(
            f"map {name!r}: moving[{m}] has a {float(shortest[0, m]):.1f} m segment, shorter than the "
            f"{float(chord[0, m]):.1f} m it travels per collision chord (speed x dt / collision_substeps); "
            "raise env.collision_substeps or space its waypoints"
        )
