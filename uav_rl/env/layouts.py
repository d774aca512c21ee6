"""Where each episode's world comes from: one fixed map, or a pool of generated ones.

A :class:`LayoutSource` hands out the ``world`` rows of the envs being reset (as a TensorDict the env
writes into its output), keeps the geodesic field of every env's world when the config needs one (a cache
of the world, too large for the tensordict), and saves and restores everything it owns for an exact resume.
"""

from __future__ import annotations

import math
import multiprocessing
import multiprocessing.util
import signal
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from uav_rl.env.config import CurriculumConfig, EnvConfig, GeodesicConfig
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

FieldJob = Future[tuple[np.ndarray, np.ndarray]]
"""A background field job: the (distance, origin) arrays of some pool rows."""
FIELD_CHUNK = 16
"""Layouts per background field job: the first chunks of a fresh pool are back before the resets reach them."""


class FieldMarcher:
    """One background process that marches geodesic fields while the trainer steps and learns.

    scikit-fmm holds the GIL, so a thread would not overlap it; a process on the other core does. Shared by every
    :class:`RandomPool` of the process (forked on first use, as a DataLoader worker is; one torch thread). The
    fields it returns are computed by the same :func:`geodesic_field` on the CPU as the synchronous path, so a
    run's numbers do not depend on whether (or when) it was used. Not used where ``fork`` is not available
    (spawn would re-run the user's script) or inside a daemonic process (a multi_sync worker may not have
    children), and given up, for synchronous marching, if its process dies.

    The process is stopped when this one exits, however it exits: a worker process of multiprocessing (joblib's
    loky workers, which run Hydra's joblib launcher) ends through multiprocessing's exit function, which joins its
    non-daemonic children before the interpreter's own exit hooks (where ``concurrent.futures`` would stop the
    pool) run, so without :meth:`shutdown` registered as its finaliser that join would wait forever.
    """

    _executor: ProcessPoolExecutor | None = None
    _broken = False

    @classmethod
    def available(cls) -> bool:
        return (not cls._broken and not multiprocessing.current_process().daemon
                and "fork" in multiprocessing.get_all_start_methods())

    @classmethod
    def submit(cls, circles: torch.Tensor, rectangles: torch.Tensor, goal: torch.Tensor, goal_radius: torch.Tensor,
               bounds: torch.Tensor, config: GeodesicConfig,
               window: tuple[torch.Tensor, float] | None) -> FieldJob | None:
        """Queue one field job (None if the process has died: march here instead)."""
        if cls._executor is None:
            cls._executor = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"),
                                                initializer=_start_marcher)
            multiprocessing.util.Finalize(None, cls.shutdown, exitpriority=100)
        c, r, g, gr, b = (t.detach().cpu().numpy() for t in (circles, rectangles, goal, goal_radius, bounds))
        centres = None if window is None else (window[0].detach().cpu().numpy(), window[1])
        try:
            return cls._executor.submit(_march, c, r, g, gr, b, config, centres)
        except BrokenProcessPool:
            cls._broken, cls._executor = True, None
            return None

    @classmethod
    def shutdown(cls) -> None:
        """Stop the process (jobs still queued are dropped); a later :meth:`submit` starts a new one."""
        executor, cls._executor = cls._executor, None
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)

    @classmethod
    def result(cls, future: FieldJob) -> tuple[np.ndarray, np.ndarray] | None:
        """The future's (distance, origin), or None if the process died (marching goes synchronous)."""
        try:
            return future.result()
        except BrokenProcessPool:
            cls._broken, cls._executor = True, None
            return None


def _start_marcher() -> None:
    """The background process's set-up: one torch thread, and the default signal dispositions, not the trainer's
    (forked mid-run, it would inherit the graceful-stop handler and ignore SIGTERM). Ctrl-C is the trainer's to
    handle: the process stops when the trainer exits."""
    torch.set_num_threads(1)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _march(circles: np.ndarray, rectangles: np.ndarray, goal: np.ndarray, goal_radius: np.ndarray,
           bounds: np.ndarray, config: GeodesicConfig,
           window: tuple[np.ndarray, float] | None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`geodesic_field` of numpy inputs on the CPU, as numpy (the background process's job)."""
    c, r, g, gr, b = (torch.from_numpy(a) for a in (circles, rectangles, goal, goal_radius, bounds))
    field = geodesic_field(c, r, g, gr, b, config,
                           window=None if window is None else (torch.from_numpy(window[0]), window[1]))
    return field.distance.numpy(), field.origin.numpy()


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

    def planning_field(self, geodesic: GeodesicConfig) -> GeodesicField:
        """The map's field marched with ``geodesic`` (the planner's settings, not necessarily the policy's)."""
        world = World.from_tensordict(self._world)
        return geodesic_field(world.circles, world.rectangles, world.goal, self.goal_radius, self.bounds, geodesic)


class Curriculum:
    """The level of ``env.curriculum``: raised by ``step`` when a window of ``episodes`` training episodes
    succeeded at least ``success`` of the time (:meth:`record` counts on the env's device, without a host
    sync; :meth:`advance` decides, at pool refills). Disabled, the level stays 1: the full count ranges."""

    def __init__(self, config: CurriculumConfig, device: torch.device) -> None:
        self.config = config
        self.level = config.start if config.enabled else 1.0
        self._tally = torch.zeros(2, dtype=torch.int64, device=device)  # episodes ended, successes

    @property
    def active(self) -> bool:
        return self.config.enabled and self.level < 1.0

    def record(self, done: torch.Tensor, success: torch.Tensor) -> None:
        """Count the episodes that ended this step (``done``) and those that reached the goal."""
        self._tally += torch.stack([done.sum(), (done & success).sum()])

    def advance(self) -> None:
        """Judge the episodes counted since the last decision, once there are ``episodes`` of them."""
        if not self.active:
            return
        episodes, successes = self._tally.tolist()
        if episodes < self.config.episodes:
            return
        if successes >= self.config.success * episodes:
            self.level = min(1.0, self.level + self.config.step)
        self._tally.zero_()

    def state_dict(self) -> dict[str, Any]:
        return {"level": self.level, "tally": self._tally.clone()}

    def load_state_dict(self, state: dict[str, Any] | None) -> None:
        if state is not None:  # checkpoints from before the curriculum have none
            self.level = float(state["level"])
            self._tally = state["tally"].to(self._tally.device)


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

    def _window(self, goal: torch.Tensor) -> tuple[torch.Tensor, float] | None:
        """Each layout's field window: a square around its start and goal (``WINDOW_PAD``), or None (the bounds)."""
        if self._window_side is None:
            return None
        start = torch.tensor([self.spec.start], dtype=goal.dtype, device=goal.device)
        return (start + goal) / 2, self._window_side

    def _field_of(self, goal: torch.Tensor, circles: torch.Tensor, rectangles: torch.Tensor) -> GeodesicField:
        """Each layout's field, on its window."""
        return geodesic_field(circles, rectangles, goal, self.goal_radius, self.bounds, self.config.geodesic,
                              window=self._window(goal))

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
            future = FieldMarcher.submit(rows["circles"], rows["rectangles"], rows["goal"], self.goal_radius,
                                         self.bounds, self.config.geodesic, self._window(rows["goal"]))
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
                                 level=level)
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
