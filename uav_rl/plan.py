"""``python -m uav_rl.plan env=mixed env.initial_heading=0.785``: the hybrid-A* reference path.

Writes ``plan.json`` (success, path_length, plan_time_s, expansions, the path, and the visibility-graph
lower bound with its relaxed path) and ``plan.png``.

With ``env.map_knowledge=sensed`` (issue #33) it flies the replanning search instead: hybrid A* on what the mapping
lidar has seen (``env.sensing.*``), flown through the env, searched anew whenever a newly known cell blocks the rest
of its plan (:class:`uav_rl.planners.PlannerPilot`, ``mode="sensed"``; docs/guide/sensed-planner.md). ``plan.json``
then holds the flight (success, the flown ``path_length``, the path) and the searches (``replans``,
``replan_time_mean_s``, ``replan_time_max_s``, the first ``plan_time_s``); ``plan.png`` draws the known map beside
the true one.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig

from uav_rl import checkpoint as ckpt
from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, PlanConfig, register_configs
from uav_rl.env.config import EnvConfig
from uav_rl.env.layouts import world_of
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.env.sensing import KnownCells, known_grid
from uav_rl.planners import plan, visibility_lower_bound
from uav_rl.plotting import plot_known_map, plot_map
from uav_rl.references import fly_replanning

register_configs()


def check_plan(cfg: PlanConfig) -> MapSpec:
    """The file: the map to plan on (read once, returned)."""
    spec = load_map(cfg.env.map)
    assert isinstance(spec, MapSpec)  # PlanConfig refuses env.map=random
    return spec


def run(cfg: PlanConfig, run_dir: Path, spec: MapSpec) -> dict[str, Any]:
    """Hybrid A* from ``env.initial_heading``; writes plan.json and plan.png."""
    torch.set_num_threads(cfg.num_threads)
    env_config = EnvConfig.from_kwargs(cfg.env.env_fields())
    bound = visibility_lower_bound(spec, uav_radius=env_config.uav_radius)
    if env_config.map_knowledge == "sensed":
        return run_sensed(cfg, run_dir, spec, env_config, bound.length)
    result = plan(spec, initial_heading=float(cfg.env.initial_heading), env_config=env_config, config=cfg.planner)
    report = {
        "map": cfg.env.map,
        "initial_heading": cfg.env.initial_heading,
        "success": result.success,
        "path_length": result.path_length,  # flown, up to the goal circle's edge
        "decision_path_length": result.decision_path_length,  # whole decisions (the paper's count)
        # Visibility graph, no turn limit: any path is at least this long (null: the goal is enclosed).
        "lower_bound": round(bound.length, 2) if math.isfinite(bound.length) else None,
        "lower_bound_path": bound.path.tolist(),
        "plan_time_s": round(result.plan_time_s, 3),
        "expansions": result.expansions,
        "path": result.path.tolist(),
        "yaw_rates": result.yaw_rates,
    }
    ckpt.write_json(run_dir / "plan.json", report)
    length = f"{result.path_length:.1f} m" if result.success else "no path"
    plot_map(spec, trajectories=[result.path] if result.success else None, path=run_dir / "plan.png",
             title=f"hybrid A* on {cfg.env.map}: {length}")
    print(f"{'found' if result.success else 'no path'}: path_length={result.path_length} m "
          f"(lower bound {bound.length:.1f} m), "
          f"plan_time_s={result.plan_time_s:.2f}, expansions={result.expansions} -> {run_dir / 'plan.json'}")
    return report


def run_sensed(cfg: PlanConfig, run_dir: Path, spec: MapSpec, env_config: EnvConfig,
               lower_bound: float) -> dict[str, Any]:
    """The replanning search flown once from ``env.initial_heading`` on ``env.map_knowledge=sensed``; writes
    plan.json and plan.png (the known map at the last decision beside the true map)."""
    assert cfg.env.initial_heading is not None  # PlanConfig refuses null
    results, searches = fly_replanning(spec, env_config, heading=float(cfg.env.initial_heading), planner=cfg.planner)
    stats, metrics = searches.summary(), results.metrics()
    success = bool(results.success[0])
    length = metrics["path_length"]
    path = results.trajectories[0]
    report = {
        "map": cfg.env.map,
        "initial_heading": cfg.env.initial_heading,
        "map_knowledge": "sensed",
        "sensing": dataclasses.asdict(env_config.sensing),
        "success": success,
        "collision": bool(results.collision[0]),
        "path_length": length,  # flown, up to the goal circle's edge
        "decision_path_length": metrics["decision_path_length"],  # whole decisions (the paper's)
        "lower_bound": round(lower_bound, 2) if math.isfinite(lower_bound) else None,
        "steps": int(results.steps[0]),
        "static_clearance_min": metrics["static_clearance_min"],  # the body's least clearance from the true map, m
        "plan_time_s": round(searches.plan_times_s[0], 4) if searches.plan_times_s else None,  # the first search
        **{key: stats[key] for key in ("searches", "replans", "replan_time_mean_s", "replan_time_max_s", "checks",
                                       "check_time_mean_s", "plan_failures")},
        "path": path.tolist(),
        "yaw_rates": results.yaw_rates[0].tolist(),
    }
    ckpt.write_json(run_dir / "plan.json", report)
    known = None
    if results.known_maps:  # (none with a prior of 1: the whole map)
        grid = known_grid(world_of(spec).bounds, env_config.sensing_resolution)
        origin = grid.origin[0].tolist()
        prior = results.known_priors[0].numpy() if results.known_priors else None
        known = KnownCells(results.known_maps[0].numpy() >= 0, (origin[0], origin[1]), grid.resolution, prior)
    shown = f"{length:.1f} m" if success else "failed"
    title = f"replanning hybrid A* on {cfg.env.map} (sensed): {shown}, {stats['replans']} replans"
    if known is not None:
        plot_known_map(spec, known, [path], path=run_dir / "plan.png", successes=[success], title=title)
    else:
        plot_map(spec, trajectories=[path], successes=[success], path=run_dir / "plan.png", title=title)
    print(f"{'reached' if success else 'failed'}: path_length={length} m, replans={stats['replans']}, "
          f"replan_time_mean_s={stats['replan_time_mean_s']}, replan_time_max_s={stats['replan_time_max_s']} "
          f"-> {run_dir / 'plan.json'}")
    return report


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="plan")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, PlanConfig, run, check=check_plan)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
