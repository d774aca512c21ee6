"""The swept test of one decision: what the path flown during a step touched first (the goal, an obstacle, a bound,
a patrol), the body's clearance along it and where it entered the goal circle."""

from __future__ import annotations

from typing import NamedTuple

import torch

from uav_rl.env import geometry
from uav_rl.env.dynamics import arc_points
from uav_rl.env.moving import centres_at, swept_clearance, swept_clearance_near
from uav_rl.env.world import NO_SEPARATION, World


class Events(NamedTuple):
    success: torch.Tensor
    collision: torch.Tensor
    out_of_bounds: torch.Tensor
    moving_collision: torch.Tensor
    moving_separation: torch.Tensor
    static_separation: torch.Tensor | None  # [N, 1], m >= 0: exact (inf with no static obstacle); None unless asked
    goal_crossing: torch.Tensor  # [N, 1]: the share of the step flown when the goal circle was entered (1: not)


def swept_events(
    position: torch.Tensor,
    heading: torch.Tensor,
    omega: torch.Tensor,
    new_position: torch.Tensor,
    step_start: torch.Tensor,
    world: World,
    *,
    speed: float,
    substep_times: torch.Tensor,
    chord: float,
    moving_centres: torch.Tensor | None = None,
    drift: torch.Tensor | None = None,
    report_clearance: bool = False,
) -> Events:
    """Success, collision and out-of-bounds flags ``[N, 1]`` from the path flown during the step.

    The arc is cut into ``len(substep_times)`` chords ending at the integrator's end position; the first
    event along the path decides the outcome, and an obstacle or bound touched in the same chord as the
    goal wins (conservative). The step is not cut at the crossing, but where it enters the goal circle is kept
    (``goal_crossing``: the chords before it plus the entry point's share of its chord, over the chords). Moving
    obstacles are tested in relative motion over each chord (:func:`uav_rl.env.moving.swept_clearance`), from
    ``step_start [N, 1]`` s; ``moving_centres [N, M, 2]``, the patrols at the step's end, feed the broad phase
    (computed if not given). The separations are over the chords flown (up to the one that ended the episode),
    the static one only with ``report_clearance``; for a body, pass the world it meets (:meth:`World.grown`): they are
    then the body's clearance. ``drift [N, 2]``: the wind the path was flown in, m/s (the arc carried by it:
    :func:`arc_points`).
    """
    s = substep_times.shape[0]
    points = arc_points(position, heading, omega, speed=speed, times=substep_times, drift=drift)  # [N, S, 2]
    ends = torch.cat([points[:, :-1], new_position.unsqueeze(1)], dim=1)
    starts = torch.cat([position.unsqueeze(1), ends[:, :-1]], dim=1)
    hit = geometry.segment_hits_circles(starts, ends, world.circles.unsqueeze(1)).any(-1)
    hit |= geometry.segment_hits_rectangles(starts, ends, world.rectangles.unsqueeze(1)).any(-1)
    moving_hit = None
    if world.moving.slots:
        chord_start = step_start + torch.cat([substep_times.new_zeros(1), substep_times[:-1]])  # [N, S]
        if torch.compiler.is_compiling():  # one fused dense test: no data-dependent shapes
            clearance = swept_clearance(starts, ends, chord_start, chord, world.moving)
        else:
            if moving_centres is None:
                moving_centres = centres_at(world.moving, step_start + chord * s)[0]
            ground_speed = speed if drift is None else speed + float(torch.linalg.vector_norm(drift, dim=-1).max())
            clearance = swept_clearance_near(starts, ends, chord_start, chord, world.moving,
                                             reach=ground_speed * chord * s, centres=moving_centres)
        moving_hit = (clearance <= 0).any(-1)  # [N, S]
        hit = hit | moving_hit
    bounds = world.bounds.unsqueeze(1)
    outside = ((ends <= bounds[..., :2]) | (ends >= bounds[..., 2:])).any(-1)
    goal_distance = geometry.segment_point_distance(starts, ends, world.goal.unsqueeze(1).unsqueeze(1))
    goal = goal_distance.squeeze(-1) <= world.goal_radius

    order = torch.arange(s, device=position.device)
    first_hit = torch.where(hit, order, s).amin(-1, keepdim=True)
    first_out = torch.where(outside, order, s).amin(-1, keepdim=True)
    first_goal = torch.where(goal, order, s).amin(-1, keepdim=True)
    success = first_goal < torch.minimum(first_hit, first_out)
    collision = ~success & (first_hit < s) & (first_hit <= first_out)
    out_of_bounds = ~success & ~collision & (first_out < s)
    # Up to the chord that ended the episode (the rest of the step is not flown).
    last = torch.minimum(torch.minimum(first_hit, first_out), first_goal)
    flown = order <= last  # [N, S]
    static_separation = None
    if report_clearance:
        static_clearance = torch.minimum(
            geometry.segment_circle_distance(starts, ends, world.circles.unsqueeze(1)).amin(-1),
            geometry.segment_rectangle_distance(starts, ends, world.rectangles.unsqueeze(1)).amin(-1))  # [N, S]
        # Clamped at 0 (touched or hit: the collision flag tells which): inside a grown box the distance is 0, not
        # a depth, so no negative value would mean the same on every shape.
        static_separation = torch.where(flown, static_clearance, torch.inf).amin(-1, keepdim=True).clamp(min=0)
    entered = first_goal.clamp(max=s - 1)  # [N, 1]
    at = entered.unsqueeze(-1).expand(-1, 1, 2)
    entry = geometry.segment_circle_entry(starts.gather(1, at).squeeze(1), ends.gather(1, at).squeeze(1), world.goal,
                                          world.goal_radius)
    goal_crossing = torch.where(success, (entered + entry) / s, 1.0)
    if moving_hit is None:
        moving_collision = torch.zeros_like(collision)
        separation = torch.full_like(position[:, :1], NO_SEPARATION)
    else:
        moving_collision = collision & moving_hit.gather(1, first_hit.clamp(max=s - 1))
        separation = torch.where(flown.unsqueeze(-1), clearance, torch.inf).amin(-1).amin(-1, keepdim=True)
    return Events(success, collision, out_of_bounds, moving_collision, separation, static_separation, goal_crossing)
