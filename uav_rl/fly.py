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

from uav_rl import checkpoint as ckpt
from uav_rl.api import Planner, outcome
from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, FlyConfig, register_configs
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.flight import resolve_device
from uav_rl.planners import visibility_lower_bound
from uav_rl.plotting import plot_known_map, plot_map

register_configs()

__all__ = ["check_fly", "fly", "main", "outcome"]


def fly(cfg: FlyConfig, run_dir: Path, inputs: tuple[Planner, MapSpec]) -> dict[str, Any]:
    """One flight of the planner's policy on the map (:meth:`Planner.plan`); writes path.json and path.png."""
    planner, spec = inputs
    torch.set_num_threads(cfg.num_threads)
    flight = planner.plan(spec, heading=cfg.heading, seed=cfg.seed)
    bound = visibility_lower_bound(spec, uav_radius=planner.record.config.env.uav_radius).length
    report = {
        "map": cfg.map,
        "checkpoint": str(planner.record.source),
        "initial_heading": flight.initial_heading,
        "success": flight.success,
        "outcome": flight.outcome,
        "path_length": flight.length,  # flown, up to the goal circle's edge
        "decision_path_length": flight.decision_length,  # whole decisions (the paper's count)
        # The body's closest approach, m (null: no such obstacle on the map).
        "static_clearance": flight.static_clearance,
        "patrol_clearance": flight.patrol_clearance,
        "steps": flight.steps,
        "lower_bound": round(bound, 2) if math.isfinite(bound) else None,
        "path": flight.positions.tolist(),
        "yaw_rates": flight.yaw_rates.tolist(),
        **({"shielded": flight.shielded} if flight.shielded is not None else {}),
    }
    ckpt.write_json(run_dir / "path.json", report)
    title = f"{spec.name}: {flight.outcome}, {flight.length:.1f} m"
    if flight.known is not None:  # a sensed flight: the map it knew at the end beside the true one
        report["discovered"] = flight.discovered
        plot_known_map(spec, flight.known, [torch.from_numpy(flight.positions)], successes=[flight.success],
                       path=run_dir / "path.png", title=title)
    else:
        plot_map(spec, trajectories=[torch.from_numpy(flight.positions)], successes=[flight.success],
                 path=run_dir / "path.png", title=title)
    ratio = f" = {flight.length / bound:.3f} x the lower bound {bound:.1f} m" if math.isfinite(bound) else ""
    by = "the refiner" if cfg.refine else "the shield"
    vetoed = f" ({flight.shielded} of them changed by {by})" if flight.shielded is not None else ""
    print(f"{flight.outcome}: {flight.length:.1f} m in {flight.steps} steps{vetoed}{ratio} -> {run_dir} "
          "(path.json, path.png)")
    return report


def check_fly(cfg: FlyConfig) -> tuple[Planner, MapSpec]:
    """The files: the map (a fixed layout) and the checkpoint, each read once and returned; the device."""
    resolve_device(cfg.device)
    spec = load_map(cfg.map)
    assert isinstance(spec, MapSpec)  # FlyConfig refuses map=random
    planner = Planner.load(cfg.checkpoint, shield=cfg.shield, refine=cfg.refine, refine_slack=cfg.refine_slack,
                           shield_margin=cfg.shield_margin, device=cfg.device, seed=cfg.seed, changes=cfg.env.changes())
    return planner, spec


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="fly")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, FlyConfig, fly, check=check_fly)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
