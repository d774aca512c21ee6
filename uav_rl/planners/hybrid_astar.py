"""Hybrid A* with the UAV's own kinematics and the env's own swept checks; space-time on moving maps.

States are continuous (x, y, heading) and binned for duplicate detection; each expansion flies one decision
with a yaw rate from a small set through :func:`uav_rl.env.step.transition` (the env's RK4 and swept
collision / goal tests, shared code, not a copy; the obstacles grown by ``env_config.uav_radius``). The cost is
path length, the last decision's counted up to where it enters the goal circle (as the env's ``flown_path_length``
and the evaluators' ``path_length``); the heuristic
max(0, |p - goal| - goal_radius) never overestimates it, so with ``batch_size=1`` the first path popped is the
shortest over the binned search graph. Larger batches pop several of the best nodes per iteration and expand
them in one tensor call: much faster, near-optimal.

On a map with moving obstacles the search is over (x, y, heading, t): t is the decision count (the UAV
flies at constant speed, so cost and time are one), the transition moves every patrol with the same
clock, and duplicates are only states in the same bin at the same decision. It is an oracle: it knows
every patrol's future, which the learned policy does not.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from uav_rl.env.config import EnvConfig
from uav_rl.env.dynamics import TWO_PI
from uav_rl.env.layouts import world_of
from uav_rl.env.maps import MapSpec
from uav_rl.env.step import StepParams, UAVState, transition
from uav_rl.env.world import World
from uav_rl.planners.config import PlannerConfig


@dataclass
class PlanResult:
    success: bool
    path: np.ndarray  # [T + 1, 2] positions, start first
    yaw_rates: list[float] = field(default_factory=list)
    headings: list[float] = field(default_factory=list)  # [T + 1] headings along the path, rad in [0, 2pi)
    path_length: float | None = None  # m flown, up to the goal circle's edge; None without a path
    decision_path_length: float | None = None  # m, whole decisions x speed x dt (the paper's count)
    plan_time_s: float = 0.0
    expansions: int = 0


def search_params(env_config: EnvConfig) -> StepParams:
    """The step parameters a search flies its expansions with: ``env_config``'s vehicle and swept test, with the
    paper observation (the cheapest: a search needs events, not observations) and no shaping (no geodesic field)."""
    reward = dataclasses.replace(env_config.reward, shaping="none")
    # The search is handed the world it plans in (the known one of a sensed map): it knows no other.
    changes = {"observation": "paper", "observe_drift": False, "reward": reward, "map_knowledge": "full"}
    return StepParams.of(EnvConfig(**{**vars(env_config), **changes}))


def plan(
    spec: MapSpec,
    *,
    initial_heading: float,
    env_config: EnvConfig | None = None,
    config: PlannerConfig | None = None,
    start: tuple[float, float] | None = None,
    start_step: int = 0,
    world: World | None = None,
) -> PlanResult:
    """Search a flyable path from ``spec.start`` with ``initial_heading`` into the goal circle.

    Args:
        spec: the layout.
        initial_heading: yaw at the start, rad.
        env_config: kinematics, decision interval, swept-check resolution and step limit of the env.
        config: search parameters.
        start: plan from here instead of ``spec.start`` (a replanning pilot's current position), m.
        start_step: decisions already flown this episode: patrols are where they are at ``start_step * dt``, and the
            plan ends by ``env_config.max_steps`` decisions in all.
        world: search in this world (leading dim 1) instead of ``spec``'s: a sensed map's known world
            (:func:`uav_rl.planners.known_world.search_world`); ``spec`` still gives the start, the goal and whether
            the search is over time.
    """
    env_config = env_config or EnvConfig()
    config = config or PlannerConfig()
    started = time.perf_counter()
    world = world_of(spec) if world is None else world
    params = search_params(env_config)
    rates = torch.tensor(config.yaw_rates, dtype=torch.float32) * env_config.omega_max
    step_length = env_config.speed * env_config.dt
    goal = np.asarray(spec.goal, dtype=np.float64)

    def heuristic(x: float, y: float) -> float:
        return max(0.0, math.hypot(x - goal[0], y - goal[1]) - spec.goal_radius)

    timed = bool(spec.moving)  # space-time: the same place later is another state

    def bin_of(x: float, y: float, heading: float, depth: int) -> tuple[int, ...]:
        key = (math.floor(x / config.xy_resolution), math.floor(y / config.xy_resolution),
               int(heading / TWO_PI * config.heading_bins) % config.heading_bins)
        return (*key, depth) if timed else key

    # Node arrays: position, heading, depth (decisions), parent index, yaw rate that led here.
    origin = spec.start if start is None else start
    nodes: list[tuple[float, float, float, int, int, float]] = [
        (float(origin[0]), float(origin[1]), initial_heading % TWO_PI, start_step, -1, 0.0)
    ]
    best_cost = {bin_of(*nodes[0][:3], start_step): 0.0}
    frontier: list[tuple[float, int, bool]] = [(heuristic(*origin), 0, False)]
    expansions = 0
    while frontier and expansions < config.max_expansions:
        batch: list[int] = []
        while frontier and len(batch) < config.batch_size:
            cost, index, is_goal = heapq.heappop(frontier)
            if is_goal:
                return _result(nodes, index, cost, step_length, started, expansions)
            batch.append(index)
        if not batch:
            break
        expansions += len(batch)
        parents = [nodes[i] for i in batch]
        k = len(rates)
        position = torch.tensor([[p[0], p[1]] for p in parents], dtype=torch.float32).repeat_interleave(k, 0)
        heading = torch.tensor([[p[2]] for p in parents], dtype=torch.float32).repeat_interleave(k, 0)
        depth = torch.tensor([[p[3]] for p in parents]).repeat_interleave(k, 0)
        omega = rates.repeat(len(parents)).unsqueeze(-1)
        result = transition(UAVState(position, heading, depth), world, omega, params)
        failed = (result.collision | result.out_of_bounds).squeeze(-1).tolist()
        success = result.success.squeeze(-1).tolist()
        flown = result.flown_length.squeeze(-1).tolist()
        new_position = result.uav.position.tolist()
        new_heading = result.uav.heading.squeeze(-1).tolist()
        for child in range(len(failed)):
            parent_index = batch[child // k]
            child_depth = parents[child // k][3] + 1
            if failed[child] or (child_depth >= env_config.max_steps and not success[child]):
                continue
            x, y = new_position[child]
            cost = (child_depth - start_step) * step_length
            nodes.append((x, y, new_heading[child], child_depth, parent_index, float(omega[child])))
            if success[child]:  # its cost: as flown, up to the goal circle's edge
                heapq.heappush(frontier, (cost - step_length + flown[child], len(nodes) - 1, True))
                continue
            key = bin_of(x, y, new_heading[child], child_depth)
            if cost >= best_cost.get(key, math.inf):
                nodes.pop()
                continue
            best_cost[key] = cost
            heapq.heappush(frontier, (cost + heuristic(x, y), len(nodes) - 1, False))
    return PlanResult(False, np.asarray([origin]), plan_time_s=time.perf_counter() - started,
                      expansions=expansions)


def _result(nodes, index: int, flown: float, step_length: float, started: float, expansions: int) -> PlanResult:
    points, headings, rates = [], [], []
    while index >= 0:
        x, y, heading, _, parent, rate = nodes[index]
        points.append((x, y))
        headings.append(heading)
        rates.append(rate)
        index = parent
    points.reverse()
    rates = rates[::-1][1:]
    return PlanResult(True, np.asarray(points), rates, headings[::-1], path_length=flown, decision_path_length=len(rates) * step_length,
                      plan_time_s=time.perf_counter() - started, expansions=expansions)
