"""``python -m uav_rl.fly map=FILE [heading=RAD] [checkpoint=PATH] [runtime=auto|exported|torch]``: one flight of a
policy on your map.

With no checkpoint it flies the shipped default policy (uav_rl/pretrained/generalist_distilled.pt, the shield-trained
generalist with the refiner distilled into it, inside the lookahead shield as it was trained): no training needed.
Writes ``path.json`` (success, outcome, path_length, steps, path [[x, y], ...], yaw_rates, runtime) and ``path.png``
into its run dir and prints one line: the outcome and the length against the visibility-graph lower bound.

A shipped policy (or an export dir) with a given heading flies through its exported files (``runtime=auto``:
:mod:`uav_rl.export.runtime`, no torch imported: start-up included, a fraction of the CPU the env costs); anything
the exported runtime cannot fly exactly as the env would (a drawn heading, the refiner, a sensed map, env changes,
a training run's checkpoint) flies the env (:class:`uav_rl.api.Planner`), the same flight either way.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import hydra
from omegaconf import DictConfig

from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, ConfigError, FlyConfig, register_configs
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.export import runtime
from uav_rl.files import write_json
from uav_rl.flight_path import FlightPath, outcome
from uav_rl.planners import visibility_lower_bound
from uav_rl.plotting import plot_known_map, plot_map

if TYPE_CHECKING:
    from uav_rl.api import Planner

register_configs()

__all__ = ["check_fly", "fly", "main", "outcome"]


def fly(cfg: FlyConfig, run_dir: Path, inputs: tuple[Planner | runtime.ExportedPlanner, MapSpec]) -> dict[str, Any]:
    """One flight of the policy on the map; writes path.json and path.png."""
    pilot, spec = inputs
    flight, pilot = _plan(cfg, pilot, spec)
    bound = visibility_lower_bound(spec, uav_radius=pilot.uav_radius).length
    report = {
        "map": cfg.map,
        "checkpoint": pilot.source,
        "runtime": "exported" if isinstance(pilot, runtime.ExportedPlanner) else "torch",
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
    write_json(run_dir / "path.json", report)
    title = f"{spec.name}: {flight.outcome}, {flight.length:.1f} m"
    if flight.known is not None:  # a sensed flight: the map it knew at the end beside the true one
        report["discovered"] = flight.discovered
        plot_known_map(spec, flight.known, [flight.positions], successes=[flight.success], path=run_dir / "path.png",
                       title=title)
    else:
        plot_map(spec, trajectories=[flight.positions], successes=[flight.success], path=run_dir / "path.png",
                 title=title)
    ratio = f" = {flight.length / bound:.3f} x the lower bound {bound:.1f} m" if math.isfinite(bound) else ""
    by = "the refiner" if cfg.refine else "the shield"
    vetoed = f" ({flight.shielded} of them changed by {by})" if flight.shielded is not None else ""
    print(f"{flight.outcome}: {flight.length:.1f} m in {flight.steps} steps{vetoed}{ratio} -> {run_dir} "
          "(path.json, path.png)")
    return report


def _plan(cfg: FlyConfig, pilot: Planner | runtime.ExportedPlanner,
          spec: MapSpec) -> tuple[FlightPath, Planner | runtime.ExportedPlanner]:
    """The flight, and who flew it: the exported runtime where it can fly this map (``runtime=auto`` falls back to
    the env for a map it cannot, e.g. one whose field it cannot march), else the env."""
    if isinstance(pilot, runtime.ExportedPlanner):
        assert cfg.heading is not None  # runtime.unsupported refuses a drawn heading
        try:
            return pilot.plan(spec, heading=cfg.heading), pilot
        except runtime.Unsupported as error:
            if cfg.runtime == "exported":
                raise ConfigError(f"runtime=exported: {error}") from None
            pilot = _torch_planner(cfg)
    import torch  # the env's flight

    torch.set_num_threads(cfg.num_threads)
    return pilot.plan(spec, heading=cfg.heading, seed=cfg.seed), pilot


def _torch_planner(cfg: FlyConfig) -> Planner:
    from uav_rl.api import Planner  # torch, TorchRL: seconds of start-up the exported runtime does without

    return Planner.load(cfg.checkpoint, shield=cfg.shield, refine=cfg.refine, refine_slack=cfg.refine_slack,
                        shield_margin=cfg.shield_margin, shield_drift=cfg.shield_drift, device=cfg.device, seed=cfg.seed,
                        changes=cfg.env.changes())


def check_fly(cfg: FlyConfig) -> tuple[Planner | runtime.ExportedPlanner, MapSpec]:
    """The files: the map (a fixed layout) and the policy, each read once and returned (the exported files where
    ``cfg.runtime`` and the flight allow, else the checkpoint, its device checked by ``Planner.load``)."""
    spec = load_map(cfg.map)
    assert isinstance(spec, MapSpec)  # FlyConfig refuses map=random
    if cfg.runtime != "torch":
        reason = runtime.unsupported(cfg)
        if reason is None:
            return runtime.ExportedPlanner.load(cfg), spec
        if cfg.runtime == "exported":
            raise ConfigError(f"runtime=exported: {reason}")
    return _torch_planner(cfg), spec


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="fly")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, FlyConfig, fly, check=check_fly)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
