"""``python -m uav_rl.plan env=mixed env.initial_heading=0.785``: the hybrid-A* reference path.

Writes ``plan.json`` (success, path_length, plan_time_s, expansions, the path, and the visibility-graph
lower bound with its relaxed path) and ``plan.png``.
"""

from __future__ import annotations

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
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.planners import plan, visibility_lower_bound
from uav_rl.plotting import plot_map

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
    result = plan(spec, initial_heading=float(cfg.env.initial_heading), env_config=env_config, config=cfg.planner)
    bound = visibility_lower_bound(spec, uav_radius=env_config.uav_radius)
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


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="plan")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, PlanConfig, run, check=check_plan)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
