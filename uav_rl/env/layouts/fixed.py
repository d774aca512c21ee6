"""One map for every episode: its world built once, checked against the collision test, broadcast."""

from __future__ import annotations

import torch
from tensordict import TensorDict

from uav_rl.env.config import EnvConfig, GeodesicConfig
from uav_rl.env.fields import GeodesicField, geodesic_field
from uav_rl.env.layouts.source import WINDOW_PAD, LayoutSource, world_of, world_tensordict
from uav_rl.env.maps import MapError, MapSpec, validate_map
from uav_rl.env.moving import MovingTensors, shortest_segment
from uav_rl.env.step import World


class FixedLayout(LayoutSource):
    """One map for every episode: its world is built once and broadcast over the batch."""

    def __init__(self, spec: MapSpec, config: EnvConfig, num_envs: int, device: torch.device) -> None:
        super().__init__(spec, config, num_envs, device)
        if config.uav_radius:  # (loading checked it for a point)
            validate_map(spec, uav_radius=config.uav_radius)
        world = world_of(spec, device)
        _check_turns(world.moving, config, spec.name)
        self._world = world_tensordict(world)
        self._batch = self._world.expand(num_envs).clone()
        if config.needs_field and not config.sensed:  # (a sensed map's fields: uav_rl.env.known_map)
            self.field = self._field_of(world.goal, world.circles, world.rectangles)
        self._window = _sensed_window(spec, device) if config.sensed else None

    @property
    def field_side(self) -> float | None:
        """A sensed map's fields are marched on a square around the start, the goal and the obstacles (WINDOW_PAD m
        beyond on every side; the paper maps' 1100 m bounds at 10 m: 41² cells, not 110²); a full map's on its bounds."""
        return self._window[1] if self._window is not None else None

    def field_window(self, goal: torch.Tensor) -> tuple[torch.Tensor, float] | None:
        return None if self._window is None else (self._window[0].expand(goal.shape[0], 2), self._window[1])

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
        return geodesic_field(world.circles, world.rectangles, world.goal, self.goal_radius, self.bounds, geodesic,
                              uav_radius=self.config.uav_radius)


def _sensed_window(spec: MapSpec, device: torch.device) -> tuple[torch.Tensor, float] | None:
    """The square a sensed map's fields are marched on: its centre ``[1, 2]`` and side, m (None: the bounds are smaller).
    It holds the start, the goal circle and every obstacle with ``WINDOW_PAD`` m to spare; beyond it everything is
    free, known or not, so the way around what the UAV knows never needs to leave it (``fields.sample`` adds the
    straight distance off it)."""
    xs = [spec.start[0], spec.goal[0] - spec.goal_radius, spec.goal[0] + spec.goal_radius]
    ys = [spec.start[1], spec.goal[1] - spec.goal_radius, spec.goal[1] + spec.goal_radius]
    for x, y, r in spec.circles:
        xs += [x - r, x + r]
        ys += [y - r, y + r]
    for x_lo, y_lo, x_hi, y_hi in spec.rectangles:
        xs += [x_lo, x_hi]
        ys += [y_lo, y_hi]
    side = max(max(xs) - min(xs), max(ys) - min(ys)) + 2 * WINDOW_PAD
    (b_x_lo, b_x_hi), (b_y_lo, b_y_hi) = spec.bounds
    if side >= min(b_x_hi - b_x_lo, b_y_hi - b_y_lo):
        return None
    centre = torch.tensor([[(max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2]], device=device)
    return centre, side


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
