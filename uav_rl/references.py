"""The yardsticks a policy's flight is measured against, for the benchmark, evaluate and plan: SPL over the
visibility-graph lower bound, hybrid A* from the episode's own heading (memoised per process), and on a sensed map
the classical rival, hybrid A* replanned on the known map with the same lidar."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch
from tqdm import tqdm

from uav_rl.env import UAVEnv
from uav_rl.env.config import DisturbanceConfig, EnvConfig
from uav_rl.env.maps import MapSpec
from uav_rl.evaluation import EpisodeResults, run_episodes
from uav_rl.planners import PlannerPilot, PlanResult, plan, visibility_lower_bound
from uav_rl.planners.config import PlannerConfig
from uav_rl.planners.pilot import PilotStats


def spl(results: EpisodeResults, bound: float) -> float | None:
    """Success weighted by path length: mean of S_i · l / max(p_i, l) with l the lower bound."""
    if not math.isfinite(bound):
        return None
    weights = bound / torch.clamp(results.path_length, min=bound)
    return float((results.success.float() * weights).mean())


_PLANNED: dict[tuple[MapSpec, float, str], PlanResult] = {}


def reference_plan(spec: MapSpec, heading: float, env_config: EnvConfig) -> PlanResult:
    """Hybrid A*'s search from ``heading``, memoised per process.

    Several checkpoints flown on one suite start from the same seeded headings, so a side-by-side benchmark
    or a study's report searches each (map, heading) once; the search is the slow part of a benchmark.
    """
    key = (spec, heading, repr(env_config))
    if key not in _PLANNED:
        _PLANNED[key] = plan(spec, initial_heading=heading, env_config=env_config)
    return _PLANNED[key]


def planner_length(spec: MapSpec, heading: float, env_config: EnvConfig) -> float | None:
    """Hybrid A*'s path length from ``heading`` (:func:`reference_plan`), None if it finds none."""
    reference = reference_plan(spec, heading, env_config)
    return reference.path_length if reference.success else None


def fly_replanning(spec: MapSpec, env_config: EnvConfig, *, heading: float,
                   planner: PlannerConfig | None = None) -> tuple[EpisodeResults, PilotStats]:
    """The sensed flight's classical rival: hybrid A* replanned on the known map whenever a new cell blocks its plan
    (:class:`~uav_rl.planners.PlannerPilot`, ``mode="sensed"``), flown once from ``heading`` through the env (the true
    world judges it); ``env_config``'s vehicle, sensing and disturbance. Its episode and its searches."""
    # The pilot reads no observation and no reward: the cheapest (no geodesic field marched per known map).
    reward = dataclasses.replace(env_config.reward, shaping="none")
    flown = dataclasses.replace(env_config, observation="sensor", reward=reward, initial_heading=heading)
    env = UAVEnv(spec, 1, seed=0, config=flown, clearance=True)
    nominal = dataclasses.replace(env_config, disturbance=DisturbanceConfig())  # it plans with the nominal model
    pilot = PlannerPilot(env.layout, nominal, mode="sensed", planner=planner)
    return run_episodes(env, pilot), pilot.stats


def optimality(env: UAVEnv, results: EpisodeResults, *, planner: bool) -> dict[str, Any]:
    """Path lengths (as flown, up to the goal circle's edge) against references: the visibility-graph lower bound
    and, with ``planner``, hybrid A* (its plan measured the same way), both for the env's ``uav_radius``.

    ``path_ratio_lower_bound`` is the mean over successful episodes of path / lower bound (>= 1);
    ``path_ratio_planner`` the mean of path / hybrid-A* path from the episode's own start heading (can be
    below 1: the planner's bins and yaw-rate set make it near-optimal, not optimal).
    """
    bound = visibility_lower_bound(env.map_spec, uav_radius=env.config.uav_radius).length
    ok = results.success.nonzero().flatten().tolist()
    paths = results.path_length
    finite = math.isfinite(bound)  # inf: the goal is enclosed (JSON has no inf: written as null)
    out: dict[str, Any] = {"path_length_lower_bound": round(bound, 2) if finite else None,
                           "path_ratio_lower_bound": float((paths[ok] / bound).mean()) if ok and finite else None}
    if planner:
        ratios, failures = [], 0
        for i in tqdm(ok, desc="planner", unit="episode", disable=not ok):
            reference = planner_length(env.map_spec, float(results.initial_heading[i]), env.config)
            if reference is not None:
                ratios.append(float(paths[i]) / reference)
            else:
                failures += 1
        out.update(path_ratio_planner=sum(ratios) / len(ratios) if ratios else None, planner_failures=failures)
    return out


def replanning_rival(spec: MapSpec, results: EpisodeResults, env_config: EnvConfig, *,
                     episodes: int) -> dict[str, Any]:
    """A sensed map's classical rival from the headings of the first ``episodes`` episodes the policy flew to the goal
    (:func:`fly_replanning`): its success, the policy's path over its path where both arrived,
    and its searches' mean and max time after the first."""
    ok = results.success.nonzero().flatten().tolist()[:episodes]
    arrived, ratios, replans = 0, [], []
    for i in ok:
        flight, searches = fly_replanning(spec, env_config, heading=float(results.initial_heading[i]))
        replans += searches.plan_times_s[1:]
        if bool(flight.success[0]):
            arrived += 1
            ratios.append(float(results.path_length[i]) / float(flight.path_length[0]))
    return {"replanner_episodes": len(ok), "replanner_success_rate": arrived / len(ok) if ok else None,
            "path_ratio_replanner": sum(ratios) / len(ratios) if ratios else None,
            "replan_time_mean_s": sum(replans) / len(replans) if replans else None,
            "replan_time_max_s": max(replans) if replans else None}
