"""A new generated map for every episode, from a pool generated in batches, with each layout's field."""

from __future__ import annotations

import math
from typing import Any

import torch
from tensordict import TensorDict

from uav_rl.env import geometry
from uav_rl.env.config import EnvConfig
from uav_rl.env.fields import GeodesicField, field_shape, geodesic_field
from uav_rl.env.generator import random_layouts, random_patrols
from uav_rl.env.geometry import real_circles, real_rectangles
from uav_rl.env.layouts.curriculum import Curriculum
from uav_rl.env.layouts.marcher import FIELD_CHUNK, FieldJob, FieldMarcher
from uav_rl.env.layouts.source import WINDOW_PAD, LayoutSource, world_tensordict
from uav_rl.env.maps import MapSpec, obstacle_tensors
from uav_rl.env.moving import MovingTensors, moving_specs, moving_tensors
from uav_rl.env.step import World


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
        self._pool_fields: GeodesicField | None = None  # of the pool's first ``_ready`` rows ([rows, X, Y], [rows, 2])
        self._ready = 0
        self._pending: list[tuple[int, int, FieldJob]] = []  # (start, stop, fields of those pool rows), in order
        self._pool_next = 0
        self._in_flight = self._empty(num_envs)  # the worlds last handed to each env
        self.curriculum: Curriculum = Curriculum(config.curriculum, device)
        if config.uav_radius >= config.random.clearance:  # the generator keeps obstacles this far from start and goal
            raise ValueError(f"uav_radius={config.uav_radius!r}: must be less than random.clearance="
                             f"{config.random.clearance!r} on map='random' (obstacles closer to the start or goal "
                             "than the body's radius would hold them)")
        random = config.random
        side = random.goal_distance[1] + 2 * (random.margin + WINDOW_PAD)
        (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
        self._window_side = side if config.geodesic.window and side < min(x_hi - x_lo, y_hi - y_lo) else None
        # A sensed map marches its fields from what each UAV knows (uav_rl.env.known_map), not from the true world.
        if config.needs_field and not config.sensed:  # (the grid checked against geodesic.max_cells before it is allocated)
            shape = field_shape(self.bounds, config.geodesic, side=self._window_side)
            self.field = GeodesicField(torch.full((num_envs, *shape), math.inf, device=device),
                                       self.bounds[:, :2].repeat(num_envs, 1), config.geodesic.resolution)

    @property
    def field_side(self) -> float | None:
        return self._window_side

    def field_window(self, goal: torch.Tensor) -> tuple[torch.Tensor, float] | None:
        """Each layout's field window: a square around its start and goal (``WINDOW_PAD``), or None (the bounds)."""
        if self._window_side is None:
            return None
        start = torch.tensor([self.spec.start], dtype=goal.dtype, device=goal.device)
        return (start + goal) / 2, self._window_side

    def _field_of(self, goal: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> GeodesicField:
        """Each layout's field, on its window."""
        return geodesic_field(circles, rectangles, goal, self.goal_radius, self.bounds, self.config.geodesic,
                              window=self.field_window(goal), uav_radius=self.config.uav_radius)

    def _pool_rows_field(self, start: int, stop: int) -> GeodesicField:
        """The fields of pool rows ``[start, stop)``, marched here."""
        assert self._pool is not None
        rows = self._pool[start:stop]
        return self._field_of(rows["goal"], rows["circles"], rows["rectangles"])

    def _append_fields(self, fields: GeodesicField) -> None:
        """Extend the ready fields by the next pool rows' ``fields``."""
        kept, rows = self._pool_fields, fields.distance.shape[0]
        if kept is not None and self._ready:
            fields = fields._replace(distance=torch.cat([kept.distance, fields.distance]),
                                     origin=torch.cat([kept.origin, fields.origin]))
        self._pool_fields = fields
        self._ready += rows

    def _fields_upto(self, stop: int) -> GeodesicField:
        """The pool's fields, ready at least to row ``stop``: from the background chunks that are done, the
        rest marched here (a chunk still running is left to finish and then skipped; same numbers either way)."""
        while self._ready < stop:
            self._pending = [chunk for chunk in self._pending if chunk[1] > self._ready]
            if self._pending and self._pending[0][0] <= self._ready and self._pending[0][2].done():
                begin, end, future = self._pending.pop(0)
                result = FieldMarcher.result(future)
                if result is not None:
                    distance, origin = (torch.from_numpy(a).to(self.device) for a in result)
                    skip = self._ready - begin
                    self._append_fields(GeodesicField(distance[skip:], origin[skip:], self.config.geodesic.resolution))
                    continue
            end = min(stop, self._pending[0][0]) if self._pending and self._pending[0][0] > self._ready else stop
            self._append_fields(self._pool_rows_field(self._ready, end))
        assert self._pool_fields is not None
        return self._pool_fields

    def _march_ahead(self, start: int) -> None:
        """Queue the fields of pool rows ``[start, end)`` in the background, :data:`FIELD_CHUNK` rows a job."""
        assert self._pool is not None
        if not self.config.geodesic.background or not FieldMarcher.available():
            return
        for begin in range(start, self._pool.shape[0], FIELD_CHUNK):
            rows = self._pool[begin:begin + FIELD_CHUNK]
            # Grown here (the job marches what it is given): the same field as _field_of's.
            circles, rectangles, _ = geometry.grow(rows["circles"], rows["rectangles"], self.bounds,
                                                   self.config.uav_radius)
            future = FieldMarcher.submit(circles, rectangles, rows["goal"], self.goal_radius,
                                         self.bounds, self.config.geodesic, self.field_window(rows["goal"]))
            if future is None:
                return
            self._pending.append((begin, begin + rows.shape[0], future))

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
            self._refill(count, generator)
        assert self._pool is not None
        taken = slice(self._pool_next, self._pool_next + count)
        self._pool_next += count
        rows = self._pool[taken]
        self._in_flight[index] = rows
        if self.field is not None:
            fields = self._fields_upto(taken.stop)
            self.field.distance[index] = fields.distance[taken]
            self.field.origin[index] = fields.origin[taken]
        return rows

    def _refill(self, count: int, generator: torch.Generator) -> None:
        """A new pool: the unused rest of the old one, in order, then ``max(count, random.batch)`` fresh layouts.
        With a field, the rows this reset takes are marched now and the others queued in the background."""
        self.curriculum.advance()
        fresh = self._generate(max(count, self.config.random.batch), generator)
        rest_fields = None
        if self._pool is not None:  # keep the unused rest, in order
            if self.field is not None and self._pool_next < self._pool.shape[0]:
                kept = self._fields_upto(self._pool.shape[0])
                rest_fields = kept._replace(distance=kept.distance[self._pool_next:],
                                            origin=kept.origin[self._pool_next:])
            fresh = TensorDict.cat([self._pool[self._pool_next:], fresh])
        self._pool, self._pool_next = fresh, 0
        self._pool_fields, self._ready, self._pending = None, 0, []
        if self.field is None:
            return
        if rest_fields is not None:
            self._append_fields(rest_fields)
        self._fields_upto(min(count, fresh.shape[0]))
        self._march_ahead(self._ready)

    def _generate(self, count: int, generator: torch.Generator) -> TensorDict:
        spec, random, dev = self.spec, self.config.random, self.device
        level = self.curriculum.level
        layouts = random_layouts(count, random, generator=generator, start=spec.start, bounds=spec.bounds, device=dev,
                                 level=level, uav_radius=self.config.uav_radius)
        worlds = self._empty(count)
        worlds["goal"], worlds["circles"], worlds["rectangles"] = layouts.goal, layouts.circles, layouts.rectangles
        if random.moving_slots:
            patrols = random_patrols(layouts.goal, spec.goal_radius, random, generator=generator, start=spec.start,
                                     bounds=spec.bounds, level=level)
            worlds["moving"] = TensorDict(patrols._asdict(), batch_size=[count])
        return worlds

    def worlds(self, index: torch.Tensor) -> World:
        return World.from_tensordict(self._in_flight[index])

    def reseed(self) -> None:
        self._pool, self._pool_fields, self._pool_next, self._ready, self._pending = None, None, 0, 0, []

    def layout(self, index: int) -> MapSpec:
        row = World.from_tensordict(self._in_flight)
        circles = [tuple(c) for c in row.circles[index][real_circles(row.circles[index])].tolist()]
        rectangles = [tuple(r) for r in row.rectangles[index][real_rectangles(row.rectangles[index])].tolist()]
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
            "curriculum": self.curriculum.state_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._in_flight = TensorDict(state["in_flight"], batch_size=[self.num_envs]).to(self.device)
        pool = state["pool"]
        self._pool = None if pool is None else TensorDict(pool, batch_size=pool["goal"].shape[:1]).to(self.device)
        self._pool_next = state["pool_next"]
        self.curriculum.load_state_dict(state.get("curriculum"))
        if self.field is not None:  # fields are a function of the worlds: recomputed, not stored
            world = World.from_tensordict(self._in_flight)
            self.field = self._field_of(world.goal, world.circles, world.rectangles)
            self._pool_fields, self._ready, self._pending = None, 0, []
            if self._pool is not None:
                self._fields_upto(self._pool.shape[0])
