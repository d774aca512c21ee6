"""``python -m uav_rl.fly map=FILE [heading=RAD] [checkpoint=PATH]``: one flight of a policy on your map.

With no checkpoint it flies the shipped default policy (uav_rl/pretrained/generalist_distilled.pt, the shield-trained
generalist with the refiner distilled into it, inside the lookahead shield as it was trained): no training needed.
Writes ``path.json`` (success, outcome, path_length, steps, path [[x, y], ...], yaw_rates) and ``path.png``
into its run dir and prints one line: the outcome and the length against the visibility-graph lower bound.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig

from uav_rl import build
from uav_rl import checkpoint as ckpt
from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, FlyConfig, register_configs
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.evaluation import run_episodes
from uav_rl.flight import flown_policy
from uav_rl.planners import visibility_lower_bound
from uav_rl.plotting import plot_map

register_configs()


def outcome(success: bool, collision: bool, out_of_bounds: bool) -> str:
    return "success" if success else "collision" if collision else "out_of_bounds" if out_of_bounds else "timeout"


def fly(cfg: FlyConfig, run_dir: Path, inputs: tuple[ckpt.PolicyCheckpoint, MapSpec]) -> dict[str, Any]:
    """One flight of the record's policy on the map; writes path.json and path.png."""
    record, spec = inputs
    torch.set_num_threads(cfg.num_threads)
    record = record.with_changes({"env.map": cfg.map, "env.initial_heading": cfg.heading, **cfg.env.changes()})
    env = build.make_env(record.config, num_envs=1, seed=cfg.seed, device=build.resolve_device(cfg.device))
    results = run_episodes(env, flown_policy(record, env, cfg))
    result = outcome(bool(results.success[0]), bool(results.collision[0]), bool(results.out_of_bounds[0]))
    bound = visibility_lower_bound(spec, uav_radius=env.config.uav_radius).length
    report = {
        "map": cfg.map,
        "checkpoint": str(record.source),
        "initial_heading": float(results.initial_heading[0]),
        "success": result == "success",
        "outcome": result,
        "path_length": float(results.path_length[0]),  # flown, up to the goal circle's edge
        "decision_path_length": float(results.decision_path_length[0]) if results.decision_path_length is not None
        else None,  # whole decisions (the paper's count)
        # The body's closest approach, m (null: no such obstacle on the map).
        "static_clearance": _finite(results.min_static_clearance),
        "patrol_clearance": _finite(results.min_separation),
        "steps": int(results.steps[0]),
        "lower_bound": round(bound, 2) if math.isfinite(bound) else None,
        "path": results.trajectories[0].tolist(),
        "yaw_rates": results.yaw_rates[0].tolist(),
        **({"shielded": int(results.shielded[0])} if results.shielded is not None else {}),
    }
    ckpt.write_json(run_dir / "path.json", report)
    plot_map(spec, trajectories=[results.trajectories[0]], successes=[report["success"]], path=run_dir / "path.png",
             title=f"{spec.name}: {result}, {report['path_length']:.1f} m")
    ratio = f" = {report['path_length'] / bound:.3f} x the lower bound {bound:.1f} m" if math.isfinite(bound) else ""
    by = "the refiner" if cfg.refine else "the shield"
    vetoed = f" ({report['shielded']} of them changed by {by})" if "shielded" in report else ""
    print(f"{result}: {report['path_length']:.1f} m in {report['steps']} steps{vetoed}{ratio} -> {run_dir} "
          "(path.json, path.png)")
    return report


def _finite(values: torch.Tensor | None) -> float | None:
    """The first episode's value, None where it is missing or inf (JSON has no inf)."""
    return float(values[0]) if values is not None and math.isfinite(float(values[0])) else None


def check_fly(cfg: FlyConfig) -> tuple[ckpt.PolicyCheckpoint, MapSpec]:
    """The files: the map (a fixed layout) and the checkpoint, each read once and returned; the device."""
    build.resolve_device(cfg.device)
    spec = load_map(cfg.map)
    assert isinstance(spec, MapSpec)  # FlyConfig refuses map=random
    return ckpt.load_policy(cfg.checkpoint), spec


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="fly")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, FlyConfig, fly, check=check_fly)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
