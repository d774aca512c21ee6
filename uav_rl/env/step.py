"""One decision of the UAV world as pure functions: swept events, observations and the full transition.

``UAVEnv`` is glue around :func:`transition`; the planners reuse :func:`swept_events` so that a planned
path is checked exactly as the env checks a flown one. Everything here is tensor-in, tensor-out (no
Python loop over envs, no hidden state), so ``torch.compile`` can fuse it (``UAVEnv(compile=True)``).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env import fields, geometry
from uav_rl.env.config import EnvConfig
from uav_rl.env.dynamics import arc_points, integrate
from uav_rl.env.fields import GeodesicField
from uav_rl.env.reward import RewardTerms, heuristic_reward, potential_shaping


class Layout(NamedTuple):
    """The static world of a batch; leading dim 1 (shared map) or N (one map per env)."""

    circles: torch.Tensor  # [1|N, C, 3]
    rectangles: torch.Tensor  # [1|N, R, 4]
    bounds: torch.Tensor  # [1|N, 4] as (x_lo, y_lo, x_hi, y_hi)
    goal: torch.Tensor  # [1|N, 2]
    goal_radius: torch.Tensor  # [1|N, 1]
    obstacle_observation: torch.Tensor  # [1|N, K]: s_o of the paper observation
    field: GeodesicField | None = None  # distance-to-goal grid [1|N, X, Y], when the config needs it


class Transition(NamedTuple):
    position: torch.Tensor
    heading: torch.Tensor
    success: torch.Tensor
    collision: torch.Tensor
    out_of_bounds: torch.Tensor
    terms: RewardTerms
    observation: torch.Tensor


def swept_events(
    position: torch.Tensor,
    heading: torch.Tensor,
    omega: torch.Tensor,
    new_position: torch.Tensor,
    layout: Layout,
    *,
    speed: float,
    substep_times: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Success, collision and out-of-bounds flags ``[N, 1]`` from the path flown during the step.

    The arc is cut into ``len(substep_times)`` chords ending at the integrator's end position; the first
    event along the path decides the outcome, and an obstacle or bound touched in the same chord as the
    goal wins (conservative). The step is not cut at the crossing.
    """
    s = substep_times.shape[0]
    points = arc_points(position, heading, omega, speed=speed, times=substep_times)  # [N, S, 2]
    ends = torch.cat([points[:, :-1], new_position.unsqueeze(1)], dim=1)
    starts = torch.cat([position.unsqueeze(1), ends[:, :-1]], dim=1)
    hit = geometry.segment_hits_circles(starts, ends, layout.circles.unsqueeze(1)).any(-1)
    hit |= geometry.segment_hits_rectangles(starts, ends, layout.rectangles.unsqueeze(1)).any(-1)
    bounds = layout.bounds.unsqueeze(1)
    outside = ((ends <= bounds[..., :2]) | (ends >= bounds[..., 2:])).any(-1)
    goal_distance = geometry.segment_point_distance(starts, ends, layout.goal.unsqueeze(1).unsqueeze(1))
    goal = goal_distance.squeeze(-1) <= layout.goal_radius

    order = torch.arange(s, device=position.device)
    first_hit = torch.where(hit, order, s).amin(-1, keepdim=True)
    first_out = torch.where(outside, order, s).amin(-1, keepdim=True)
    first_goal = torch.where(goal, order, s).amin(-1, keepdim=True)
    success = first_goal < torch.minimum(first_hit, first_out)
    collision = ~success & (first_hit < s) & (first_hit <= first_out)
    out_of_bounds = ~success & ~collision & (first_out < s)
    return success, collision, out_of_bounds


def observe(
    position: torch.Tensor, heading: torch.Tensor, layout: Layout, config: EnvConfig, ray_angles: torch.Tensor
) -> torch.Tensor:
    """The ``observation`` entry for ``config.observation`` (``paper``, ``sensor``, ``sensor_geodesic``): ``[N, D]``."""
    cos_h, sin_h = torch.cos(heading), torch.sin(heading)
    n, scale = position.shape[0], config.position_scale
    if config.observation in ("sensor", "sensor_geodesic"):
        to_goal = layout.goal - position
        distance = torch.linalg.vector_norm(to_goal, dim=-1, keepdim=True).clamp(min=1e-6)
        # Goal bearing in the body frame: the goal direction rotated by -heading.
        forward = (to_goal[:, :1] * cos_h + to_goal[:, 1:] * sin_h) / distance
        left = (to_goal[:, 1:] * cos_h - to_goal[:, :1] * sin_h) / distance
        angles = heading + ray_angles
        directions = torch.stack([torch.cos(angles), torch.sin(angles)], dim=-1)
        rays = geometry.ray_distances(
            position, directions, layout.circles, layout.rectangles, layout.bounds, config.ray_range
        )
        sensor = [distance / scale, forward, left, cos_h, sin_h, rays / config.ray_range]
        if config.observation == "sensor_geodesic":
            sensor.append(_geodesic_cue(position, cos_h, sin_h, layout, config))
        return torch.cat(sensor, dim=-1)
    goal = torch.cat([layout.goal.expand(n, 2), layout.goal_radius.expand(n, 1)], dim=-1) / scale
    speed = torch.ones_like(cos_h)  # v_p / speed: constant, kept because s_p holds it (section IV.B)
    # s = [s_p, s_o, s_g]; heading as (cos, sin) rather than an angle is our deviation (no 2π jump).
    return torch.cat([position / scale, speed, cos_h, sin_h, layout.obstacle_observation.expand(n, -1), goal], dim=-1)


def _geodesic_cue(
    position: torch.Tensor, cos_h: torch.Tensor, sin_h: torch.Tensor, layout: Layout, config: EnvConfig
) -> torch.Tensor:
    """Geodesic distance / position_scale and the descent direction in the body frame (forward, left)."""
    if layout.field is None:
        raise ValueError("observation='sensor_geodesic' needs the layout's geodesic field (layout.field is None)")
    distance, direction = fields.descent(layout.field, position, cap=config.geodesic.cap)
    forward = direction[:, :1] * cos_h + direction[:, 1:] * sin_h
    left = direction[:, 1:] * cos_h - direction[:, :1] * sin_h
    return torch.cat([distance / config.position_scale, forward, left], dim=-1)


def geodesic_distance(points: torch.Tensor, layout: Layout, config: EnvConfig) -> torch.Tensor:
    """The geodesic distance to the goal at ``points [N, P, 2]``: ``[N, P]``, m (capped)."""
    if layout.field is None:
        raise ValueError("reward.shaping='geodesic' needs the layout's geodesic field (layout.field is None)")
    return fields.sample(layout.field, points, cap=config.geodesic.cap)


def transition(
    position: torch.Tensor,
    heading: torch.Tensor,
    omega: torch.Tensor,
    decisions: torch.Tensor,
    layout: Layout,
    config: EnvConfig,
    substep_times: torch.Tensor,
    ray_angles: torch.Tensor,
) -> Transition:
    """Integrate eq. (15) over one decision, detect the step's events and score it with eq. (11)-(14).

    Args:
        position, heading: state before the step, ``[N, 2]`` and ``[N, 1]``.
        omega: yaw rate, already clamped to the bounds, ``[N, 1]``.
        decisions: L_step, decisions taken this episode including this one, ``[N, 1]``.
        layout: the static world.
        config: the env parameters.
        substep_times: chord end times of the swept test, ``[S]``.
        ray_angles: range-finder angles relative to the heading, ``[K]``.
    """
    new_position, new_heading = integrate(
        position, heading, omega, speed=config.speed, dt=config.dt, integrator=config.integrator
    )
    success, collision, out_of_bounds = swept_events(
        position, heading, omega, new_position, layout, speed=config.speed, substep_times=substep_times
    )
    terms = heuristic_reward(
        goal_distance=torch.linalg.vector_norm(new_position - layout.goal, dim=-1, keepdim=True),
        previous_goal_distance=torch.linalg.vector_norm(position - layout.goal, dim=-1, keepdim=True),
        obstacle_distance=geometry.obstacle_distance(new_position, layout.circles, layout.rectangles).unsqueeze(-1),
        reached_goal=success,
        out_of_bounds=out_of_bounds,
        collided=collision,
        decisions=decisions,
        goal_radius=layout.goal_radius,
        params=config.reward,
    )
    if config.reward.shaping == "geodesic":
        # Both ends of the step in one lookup.
        ends = geodesic_distance(torch.stack([position, new_position], dim=1), layout, config)
        shaping = potential_shaping(
            geodesic=ends[:, 1:],
            previous_geodesic=ends[:, :1],
            reached_goal=success,
            failed=collision | out_of_bounds,
            params=config.reward,
        )
        terms = terms._replace(shaping=shaping)
    observation = observe(new_position, new_heading, layout, config, ray_angles)
    return Transition(new_position, new_heading, success, collision, out_of_bounds, terms, observation)
