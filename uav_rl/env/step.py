"""One decision of the UAV world as pure functions: observations and the transition (the world: ``world.py``; the
swept test: ``swept.py``).

``UAVEnv`` is glue around :func:`transition`; the planners call it too, so that a planned path is checked
exactly as the env checks a flown one. Everything here is tensor-in, tensor-out (no Python loop over envs,
no hidden state), so ``torch.compile`` can fuse it (``UAVEnv(compile=True)``).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env import fields, geometry
from uav_rl.env.config import EnvConfig
from uav_rl.env.disturbance import Disturbance, perturb_rays
from uav_rl.env.dynamics import TWO_PI, integrate
from uav_rl.env.fields import GeodesicField
from uav_rl.env.reward import RewardTerms, heuristic_reward, potential_shaping
from uav_rl.env.swept import Events, swept_events
from uav_rl.env.world import NO_SEPARATION, Obstacles, World, advance_world, empty_moving

__all__ = ["NO_SEPARATION", "CueValues", "Events", "Obstacles", "Step", "StepParams", "UAVState", "World",
           "advance_world", "cue_points", "cue_values", "empty_moving", "geodesic_distance", "observe",
           "obstacle_observation", "swept_events", "transition"]

class UAVState(NamedTuple):
    """The UAV's entries of the tensordict."""

    position: torch.Tensor  # [N, 2]
    heading: torch.Tensor  # [N, 1], rad in [0, 2π)
    step_count: torch.Tensor  # [N, 1] int64: decisions taken this episode (time = step_count * dt)


class StepParams(NamedTuple):
    """What a step needs besides the state: the config, its derived constants and the geodesic field."""

    config: EnvConfig
    substep_times: torch.Tensor  # [S]: chord end times of the swept test within a step, s
    ray_angles: torch.Tensor  # [K]: range-finder angles relative to the heading
    field: GeodesicField | None = None  # distance-to-goal grid [N|1, X, Y], when the config needs it
    patch: torch.Tensor | None = None  # [P, 2]: the cue's patch points but the centre, (forward, left) m
    clearance: bool = False  # also measure the step's static_separation (a report: it costs a few % of a step)

    @classmethod
    def of(cls, config: EnvConfig, device: torch.device | str = "cpu", field: GeodesicField | None = None, *,
           clearance: bool = False) -> StepParams:
        substeps = torch.arange(1, config.collision_substeps + 1, device=device) * (
            config.dt / config.collision_substeps
        )
        rays = torch.arange(config.n_rays, device=device) * (TWO_PI / config.n_rays)
        patch = None
        if config.geodesic.patch:
            half = config.geodesic.patch // 2
            steps = torch.arange(-half, half + 1, device=device, dtype=torch.float32) * config.geodesic.patch_spacing
            grid = torch.stack(torch.meshgrid(steps, steps, indexing="ij"), dim=-1).reshape(-1, 2)
            patch = grid[torch.linalg.vector_norm(grid, dim=-1) > 0]
        return cls(config, substeps, rays, field, patch, clearance)


class Step(NamedTuple):
    uav: UAVState
    success: torch.Tensor  # [N, 1] bool
    collision: torch.Tensor
    out_of_bounds: torch.Tensor
    moving_collision: torch.Tensor  # the collision was with a moving obstacle
    moving_separation: torch.Tensor  # [N, 1]: least distance to a moving obstacle's surface during the step, m
    # (exact up to moving.NEAR = 50 m; beyond, a lower bound above 50 m)
    terms: RewardTerms
    observation: torch.Tensor
    static_separation: torch.Tensor | None  # [N, 1]: least distance to a static obstacle's surface during the step,
    # m, >= 0 (0: touched or hit; with params.clearance, else None)
    flown_length: torch.Tensor  # [N, 1]: metres flown this step up to the goal circle's edge (speed x dt if not entered)


def observe(uav: UAVState, world: World, obstacles: Obstacles, params: StepParams,
            cue: CueValues | None = None, disturbance: Disturbance | None = None) -> torch.Tensor:
    """The ``observation`` entry for ``config.observation`` (``paper``, ``sensor``, ``sensor_geodesic``): ``[N, D]``.

    ``obstacles`` is the world at the UAV's time (:func:`advance_world`): rays see moving obstacles where
    they are now. ``cue``: the field's values the geodesic cue reads, when the caller has looked them up.
    ``disturbance``: its beam noise and dropout perturb the rays (:func:`perturb_rays`).
    """
    config = params.config
    position, heading = uav.position, uav.heading
    cos_h, sin_h = torch.cos(heading), torch.sin(heading)
    n, scale = position.shape[0], config.position_scale
    if config.observation in ("sensor", "sensor_geodesic"):
        to_goal = world.goal - position
        distance = torch.linalg.vector_norm(to_goal, dim=-1, keepdim=True).clamp(min=1e-6)
        # Goal bearing in the body frame: the goal direction rotated by -heading.
        forward = (to_goal[:, :1] * cos_h + to_goal[:, 1:] * sin_h) / distance
        left = (to_goal[:, 1:] * cos_h - to_goal[:, :1] * sin_h) / distance
        angles = heading + params.ray_angles
        directions = torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)
        rays = geometry.ray_distances(
            position, directions, obstacles.circles, obstacles.rectangles, world.bounds, config.ray_range
        )
        rays = perturb_rays(rays, disturbance, config.ray_range)
        sensor = [distance / scale, forward, left, cos_h, sin_h, rays / config.ray_range]
        if config.observation == "sensor_geodesic":
            sensor.append(_geodesic_cue(position, cos_h, sin_h, params, cue))
        if config.observed_moving:
            sensor.append(_nearest_moving(position, cos_h, sin_h, world, obstacles, config))
        return torch.cat(sensor, dim=-1)
    goal = torch.cat([world.goal.expand(n, 2), world.goal_radius.expand(n, 1)], dim=-1) / scale
    speed = torch.ones_like(cos_h)  # v_p / speed: constant, kept because s_p holds it (section IV.B)
    # s = [s_p, s_o, s_g]; heading as (cos, sin) rather than an angle is our deviation (no 2π jump).
    return torch.cat([position / scale, speed, cos_h, sin_h, obstacle_observation(world, obstacles, config).expand(n, -1),
                      goal], dim=-1)


def obstacle_observation(world: World, obstacles: Obstacles, config: EnvConfig) -> torch.Tensor:
    """s_o of the paper observation: obstacle parameters / position_scale (pads as 0), then per moving slot
    its current (x, y, r) / position_scale and velocity / speed: ``[N|1, K]``."""
    scale = config.position_scale
    real_c = geometry.real_circles(world.circles).unsqueeze(-1)
    real_r = geometry.real_rectangles(world.rectangles).unsqueeze(-1)
    parts = [torch.where(real_c, world.circles / scale, 0.0).flatten(-2),
             torch.where(real_r, world.rectangles / scale, 0.0).flatten(-2)]
    if world.moving.slots:
        radius = world.moving.radius.unsqueeze(-1).expand(*obstacles.moving_centres.shape[:2], 1)
        moving = torch.cat([obstacles.moving_centres / scale, radius / scale,
                            obstacles.moving_velocities / config.speed], dim=-1)
        real_m = radius > 0
        parts = [p.expand(moving.shape[0], -1) for p in parts]
        parts.append(torch.where(real_m, moving, 0.0).flatten(-2))
    return torch.cat(parts, dim=-1)


MOVING_FEATURES = 5
"""Entries per observed moving obstacle: body-frame offset (forward, left) / position_scale, body-frame
relative velocity (forward, left) / speed, radius / position_scale (0 in an empty slot)."""


def _nearest_moving(position: torch.Tensor, cos_h: torch.Tensor, sin_h: torch.Tensor, world: World,
                    obstacles: Obstacles, config: EnvConfig) -> torch.Tensor:
    """The ``observed_moving`` nearest moving obstacles within ``ray_range`` of the UAV, nearest first, zero-padded."""
    k, n = config.observed_moving, position.shape[0]
    out = position.new_zeros(n, k, MOVING_FEATURES)
    m = world.moving.slots
    if m == 0:
        return out.flatten(1)
    offset = obstacles.moving_centres - position.unsqueeze(1)  # [N, M, 2]
    radius = world.moving.radius.expand(n, m)
    surface = torch.linalg.vector_norm(offset, dim=-1) - radius
    seen = (radius > 0) & (surface <= config.ray_range)
    surface = torch.where(seen, surface, torch.inf)
    take = min(k, m)
    order = surface.topk(take, dim=-1, largest=False).indices  # [N, take]
    relative_velocity = obstacles.moving_velocities.expand(n, m, 2) - (
        config.speed * torch.cat([cos_h, sin_h], dim=-1)).unsqueeze(1)

    def body(v: torch.Tensor) -> torch.Tensor:  # [N, M, 2] world -> body frame (forward, left)
        c, s = cos_h.unsqueeze(1), sin_h.unsqueeze(1)
        return torch.cat([v[..., :1] * c + v[..., 1:] * s, v[..., 1:] * c - v[..., :1] * s], dim=-1)

    features = torch.cat([body(offset) / config.position_scale, body(relative_velocity) / config.speed,
                          radius.unsqueeze(-1) / config.position_scale], dim=-1)  # [N, M, 5]
    chosen = features.gather(1, order.unsqueeze(-1).expand(n, take, MOVING_FEATURES))
    visible = seen.gather(1, order).unsqueeze(-1)
    out[:, :take] = torch.where(visible, chosen, 0.0)
    return out.flatten(1)


class CueValues(NamedTuple):
    """The field's values the geodesic cue reads at the UAV: its :func:`~uav_rl.env.fields.descent`, and the
    values at the patch points (None without a patch)."""

    distance: torch.Tensor  # [N, 1], m
    direction: torch.Tensor  # [N, 2], unit (or zero)
    patch: torch.Tensor | None  # [N, P], m


def cue_points(position: torch.Tensor, cos_h: torch.Tensor, sin_h: torch.Tensor, params: StepParams) -> torch.Tensor:
    """Where the cue samples the field: the five descent points, then the patch's (body frame): ``[N, 5 + P, 2]``."""
    assert params.field is not None
    points = fields.descent_points(params.field, position)
    if params.patch is None:
        return points
    ahead, aside = params.patch[:, 0], params.patch[:, 1]  # forward, left
    x = position[:, :1] + ahead * cos_h - aside * sin_h  # [N, P]
    y = position[:, 1:] + ahead * sin_h + aside * cos_h
    return torch.cat([points, torch.stack([x, y], dim=-1)], dim=1)


def cue_values(values: torch.Tensor, params: StepParams) -> CueValues:
    """:class:`CueValues` from the field's values at :func:`cue_points` (``[N, 5 + P]``)."""
    assert params.field is not None
    distance, direction = fields.descent_of(values[:, :5], params.field.resolution)
    return CueValues(distance, direction, values[:, 5:] if params.patch is not None else None)


def _geodesic_cue(position: torch.Tensor, cos_h: torch.Tensor, sin_h: torch.Tensor, params: StepParams,
                  cue: CueValues | None = None) -> torch.Tensor:
    """Geodesic distance / position_scale, the descent direction in the body frame (forward, left), and with a
    patch the field's slope from the UAV to each patch point, clipped to [-1, 3]."""
    if params.field is None:
        raise ValueError("observation='sensor_geodesic' needs the geodesic field (params.field is None)")
    if cue is None:
        cue = cue_values(geodesic_distance(cue_points(position, cos_h, sin_h, params), params), params)
    forward = cue.direction[:, :1] * cos_h + cue.direction[:, 1:] * sin_h
    left = cue.direction[:, 1:] * cos_h - cue.direction[:, :1] * sin_h
    entries = [cue.distance / params.config.position_scale, forward, left]
    if cue.patch is not None and params.patch is not None:
        slope = (cue.patch - cue.distance) / torch.linalg.vector_norm(params.patch, dim=-1)
        entries.append(slope.clamp(-1.0, 3.0))
    return torch.cat(entries, dim=-1)


def geodesic_distance(points: torch.Tensor, params: StepParams) -> torch.Tensor:
    """The geodesic distance to the goal at ``points [N, P, 2]``: ``[N, P]``, m (capped)."""
    if params.field is None:
        raise ValueError("reward.shaping='geodesic' needs the geodesic field (params.field is None)")
    return fields.sample(params.field, points, cap=params.config.geodesic.cap)


def transition(uav: UAVState, world: World, action: torch.Tensor, params: StepParams,
               disturbance: Disturbance | None = None) -> Step:
    """Integrate eq. (15) over one decision, detect the step's events and score it with eq. (11)-(14).

    Args:
        uav: the state before the step (``step_count`` decisions taken: the step starts at ``step_count * dt``).
        world: the episode's world; moving obstacles move with the UAV's clock.
        action: yaw rate ``[N, 1]``, clamped here to ``[-omega_max, omega_max]``.
        params: the env parameters, their derived constants and the geodesic field.
        disturbance: the step's wind and ray perturbation (None: nominal); events and reward see the true flight.

    The reward's obstacle terms (d2, proximity) and the observation use the obstacles where they are at the
    end of the step.
    """
    config = params.config
    position, heading = uav.position, uav.heading
    omega = action.clamp(-config.omega_max, config.omega_max)
    decisions = uav.step_count + 1
    drift = None if disturbance is None else disturbance.drift
    new_position, new_heading = integrate(
        position, heading, omega, speed=config.speed, dt=config.dt, integrator=config.integrator, drift=drift
    )
    step_start = uav.step_count.to(position.dtype) * config.dt
    after = advance_world(world, step_start + config.dt)
    events = swept_events(position, heading, omega, new_position, step_start, world.grown(config.uav_radius),
                          speed=config.speed,
                          substep_times=params.substep_times, chord=config.dt / config.collision_substeps,
                          moving_centres=after.moving_centres, drift=drift, report_clearance=params.clearance)
    terms = heuristic_reward(
        goal_distance=torch.linalg.vector_norm(new_position - world.goal, dim=-1, keepdim=True),
        previous_goal_distance=torch.linalg.vector_norm(position - world.goal, dim=-1, keepdim=True),
        obstacle_distance=_clearance(geometry.obstacle_distance(new_position, after.circles, after.rectangles),
                                     config.uav_radius).unsqueeze(-1),
        reached_goal=events.success,
        out_of_bounds=events.out_of_bounds,
        collided=events.collision,
        decisions=decisions,
        goal_radius=world.goal_radius,
        params=config.reward,
    )
    cue = None
    if config.reward.shaping == "geodesic":
        # One lookup: both ends of the step, and with the cue every point around the end that it observes.
        if config.observation == "sensor_geodesic" and params.field is not None:
            points = cue_points(new_position, torch.cos(new_heading), torch.sin(new_heading), params)
            values = geodesic_distance(torch.cat([points, position.unsqueeze(1)], dim=1), params)
            cue = cue_values(values[:, :-1], params)
            ends = torch.stack([values[:, -1], values[:, 0]], dim=1)
        else:
            ends = geodesic_distance(torch.stack([position, new_position], dim=1), params)
        shaping = potential_shaping(
            geodesic=ends[:, 1:],
            previous_geodesic=ends[:, :1],
            reached_goal=events.success,
            failed=events.collision | events.out_of_bounds,
            params=config.reward,
        )
        terms = terms._replace(shaping=shaping)
    if config.reward.scale != 1.0:
        terms = RewardTerms(*(term * config.reward.scale for term in terms))
    new_uav = UAVState(new_position, new_heading, decisions)
    observation = observe(new_uav, world, after, params, cue, disturbance)
    return Step(new_uav, events.success, events.collision, events.out_of_bounds, events.moving_collision,
                events.moving_separation, terms, observation, events.static_separation,
                events.goal_crossing * (config.speed * config.dt))


def _clearance(distance: torch.Tensor, uav_radius: float) -> torch.Tensor:
    """The body's clearance from the distance to the surfaces (the distance itself for the point UAV)."""
    return distance - uav_radius if uav_radius else distance
