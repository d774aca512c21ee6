"""The heuristic reward of eq. (11)-(14) as a pure function that also returns its terms."""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env.config import RewardConfig


class RewardTerms(NamedTuple):
    """Each term of R = r1 + r2 + r3 + a / d1 + r_collision (+ shaping F + step cost), ``[..., 1]`` float."""

    r1: torch.Tensor
    r2: torch.Tensor
    r3: torch.Tensor
    distance: torch.Tensor
    collision: torch.Tensor
    shaping: torch.Tensor  # 0 unless reward.shaping is on
    step: torch.Tensor  # reward.step_cost on every decision (0 by default)

    @property
    def total(self) -> torch.Tensor:
        return self.r1 + self.r2 + self.r3 + self.distance + self.collision + self.shaping + self.step


def heuristic_reward(
    *,
    goal_distance: torch.Tensor,
    previous_goal_distance: torch.Tensor,
    obstacle_distance: torch.Tensor,
    reached_goal: torch.Tensor,
    out_of_bounds: torch.Tensor,
    collided: torch.Tensor,
    decisions: torch.Tensor,
    goal_radius: torch.Tensor | float,
    params: RewardConfig,
) -> RewardTerms:
    """Eq. (11)-(14) with the constants of ``params``; all inputs ``[..., 1]``.

    Args:
        goal_distance: d1(t), end position to goal centre, m.
        previous_goal_distance: d1(t-1), m.
        obstacle_distance: d2(t), end position to the nearest obstacle surface, m.
        reached_goal: the goal circle was entered during this step.
        out_of_bounds: the UAV left the bounds during this step.
        collided: the UAV touched an obstacle during this step.
        decisions: L_step, decisions taken this episode including this one.
        goal_radius: floor of d1 in a / d1, so the shaping stays bounded at the goal (our choice).
        params: the reward constants.
    """
    zero = torch.zeros_like(goal_distance)
    # eq. (11): the goal case takes precedence, then proximity, then progress.
    progress = torch.where(goal_distance < previous_goal_distance, zero, zero + params.not_closer)
    r1 = torch.where(obstacle_distance < params.d_obs, zero + params.near_obstacle, progress)
    r1 = torch.where(reached_goal, zero + params.goal_bonus, r1)
    r2 = torch.where(out_of_bounds, zero + params.out_of_bounds, zero)  # eq. (12)
    r3 = torch.where(reached_goal, params.c - decisions.to(goal_distance.dtype) / 2, zero)  # eq. (13)
    distance = params.a / torch.clamp(goal_distance, min=goal_radius)  # eq. (14)
    collision = torch.where(collided, zero + params.collision_penalty, zero)
    step = zero + params.step_cost  # not in the paper: a charge per decision, i.e. per speed * dt metres flown
    return RewardTerms(r1=r1, r2=r2, r3=r3, distance=distance, collision=collision, shaping=zero, step=step)


def potential_shaping(
    *,
    geodesic: torch.Tensor,
    previous_geodesic: torch.Tensor,
    reached_goal: torch.Tensor,
    failed: torch.Tensor,
    params: RewardConfig,
) -> torch.Tensor:
    """F = γΦ(s') − Φ(s) with Φ = −geodesic distance / shaping_scale (Ng, Harada & Russell 1999).

    Φ is 0 on the goal circle, and Φ(s') = 0 when the goal is reached (the goal step scores the distance
    that was left). A collision or an exit (``failed``) keeps the potential it had, Φ(s') = Φ(s): its end point
    lies inside an obstacle or off the grid, and a zero there would cash in the whole remaining distance at
    once. Over an episode the shaping sums to γ^T Φ_end − Φ(s_0), with Φ_end = 0 at the goal, the last
    potential before a failure, and Φ(s_T) at truncation. All inputs ``[..., 1]``.
    """
    previous = -previous_geodesic / params.shaping_scale
    potential = torch.where(failed, previous, -geodesic / params.shaping_scale)
    return params.shaping_gamma * torch.where(reached_goal, torch.zeros_like(potential), potential) - previous
