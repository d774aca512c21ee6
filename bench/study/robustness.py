"""The vehicle in a harder world: the shipped planner, the policy alone and hybrid A* (open loop and replanned) at
each body radius and disturbance of ``bench/study/robustness.yaml``.

    python -m bench.study.robustness [--suites heldout moving] [--conditions nominal radius_1 ...]
        [--fliers planner policy open_loop replan] [--checkpoint NAME] [--episodes 100]
        [--open-loop-episodes 20] [--replan-episodes 4] [--planner-episodes 4] [--jobs 2]
        [--section robustness] [--no-write]

Every flier flies every map of each suite under each condition from the same seeded headings
(``uav_rl.benchmark``'s, seed 0 + 20 000): ``planner`` is the checkpoint as shipped (inside its shield),
``policy`` the same network alone (``shield=false``), ``open_loop`` hybrid A*'s plan from the first pose replayed
whatever happens, ``replan`` hybrid A* searched again from the pose at every decision (both plan with the nominal
model: the body radius, no disturbance; on patrol maps they are space-time oracles that know every patrol's
future). The searches cost ~0.1-1 s each, so the pilots fly fewer episodes per map (``--open-loop-episodes``,
``--replan-episodes``). Per row: success, collisions split into static and patrol, the body's clearance (per
episode the closest approach to the static obstacles and to the patrols; mean, 5th percentile, minimum over the
episodes), the mean flown path / hybrid A* from the same heading (the first ``--planner-episodes`` successful
episodes of each map) and, for the planner, the share of decisions its shield changed. Writes section
``--section`` on docs/studies/robustness.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import torch
import yaml

from bench.common import STUDIES, display_name, fmt, publish
from uav_rl import build
from uav_rl.benchmark import SEED_OFFSET, fly_map, map_spec, suite_maps
from uav_rl.checkpoint import PolicyCheckpoint, load_policy
from uav_rl.config import BenchmarkConfig
from uav_rl.env.config import EnvConfig
from uav_rl.env.config.disturbance import DisturbanceConfig
from uav_rl.evaluation import EpisodeResults, run_episodes
from uav_rl.flight import episode_envs
from uav_rl.planners import PlannerPilot
from uav_rl.references import planner_length

PAGE = STUDIES / "robustness.md"
CONDITIONS_FILE = Path(__file__).with_suffix(".yaml")
FLIERS = {"planner": "shipped planner (its shield)", "policy": "policy alone", "open_loop": "hybrid A* open loop",
          "replan": "hybrid A* replanned every decision"}


def conditions() -> dict[str, dict[str, Any]]:
    """The study's conditions: name -> {label, overrides}."""
    return yaml.safe_load(CONDITIONS_FILE.read_text())


def nominal(config: EnvConfig) -> EnvConfig:
    """What the pilots plan with: the env's vehicle and world, without the disturbance."""
    return dataclasses.replace(config, disturbance=DisturbanceConfig())


def fly_pilot(record: PolicyCheckpoint, spec_path: Path, mode: str, episodes: int) -> tuple[EpisodeResults, Any]:
    """Hybrid A* flown by :class:`PlannerPilot` on one map: its episodes and its search statistics."""
    env = build.make_env(record.with_changes({"env.map": str(spec_path)}).config, num_envs=episode_envs(episodes),
                         seed=BenchmarkConfig().seed + SEED_OFFSET, device="cpu")
    pilot = PlannerPilot(env.layout, nominal(env.config), mode=mode)
    return run_episodes(env, pilot, episodes=episodes), pilot.stats


def fly(source: str, suite: str, condition: str, flier: str, episodes: int, planner_episodes: int) -> dict[str, Any]:
    """One flier on every map of one suite under one condition: the pooled episodes' row."""
    torch.set_num_threads(1)
    settings = conditions()[condition]
    record = load_policy(source).with_changes(settings["overrides"])
    pooled: dict[str, list[torch.Tensor]] = {"success": [], "collision": [], "moving": [], "static": [], "patrol": []}
    ratios, shielded, decisions, searches, search_s = [], 0, 0, 0, 0.0
    for path in suite_maps(suite):
        spec = map_spec(path)
        if flier in ("planner", "policy"):
            # The planner inside its shield even for a policy trained without one (generalist_patrols), as labelled.
            cfg = BenchmarkConfig(episodes=episodes, planner_episodes=0, shield=flier != "policy",
                                  shield_margin=float(settings.get("shield_margin", 0.0)),
                                  shield_drift=bool(settings.get("shield_drift", False)) and flier != "policy")
            _, results = fly_map(record.with_changes({"env.map": str(path)}), spec, cfg, torch.device("cpu"))
            if results.shielded is not None:
                shielded += int(results.shielded.sum())
        else:
            results, stats = fly_pilot(record, path, flier, episodes)
            searches += len(stats.plan_times_s)
            search_s += sum(stats.plan_times_s)
        decisions += int(results.steps.sum())
        env_config = record.with_changes({"env.map": str(path)}).config.env
        reference_config = nominal(EnvConfig.from_kwargs(env_config.env_fields()))
        for i in results.success.nonzero().flatten().tolist()[:planner_episodes]:
            reference = planner_length(spec, float(results.initial_heading[i]), reference_config)
            if reference is not None:
                ratios.append(float(results.path_length[i]) / reference)
        moving = results.moving_collision if results.moving_collision is not None else torch.zeros_like(
            results.collision)
        pooled["success"].append(results.success)
        pooled["collision"].append(results.collision)
        pooled["moving"].append(moving)
        nowhere = torch.full_like(results.path_length, math.inf)  # no such obstacle met
        pooled["static"].append(results.min_static_clearance if results.min_static_clearance is not None else nowhere)
        pooled["patrol"].append(results.min_separation if results.min_separation is not None else nowhere)
    cat = {key: torch.cat(values) for key, values in pooled.items()}
    row = {"episodes": len(cat["success"]), "success": float(cat["success"].float().mean()),
           "static_collision": float((cat["collision"] & ~cat["moving"]).float().mean()),
           "patrol_collision": float(cat["moving"].float().mean()),
           "static": spread(cat["static"]), "patrol": spread(cat["patrol"]),
           "path_ratio_planner": sum(ratios) / len(ratios) if ratios else None, "planner_episodes": len(ratios),
           "shield_rate": shielded / max(decisions, 1) if flier == "planner" else None,
           "search_mean_s": search_s / searches if searches else None}
    print(f"{Path(suite).name} · {condition} · {flier}: {cells(row)}", flush=True)
    return row


def spread(clearance: torch.Tensor) -> dict[str, float] | None:
    """Mean, 5th percentile and minimum of the finite per-episode clearances, m (None: no episode met one)."""
    finite = clearance[torch.isfinite(clearance)].double()
    if not len(finite):
        return None
    return {"mean": float(finite.mean()), "p5": float(torch.quantile(finite, 0.05)), "min": float(finite.min())}


def clearance_cell(values: dict[str, float] | None) -> str:
    return "–" if values is None else f"{values['mean']:.1f} / {values['p5']:.2f} / {values['min']:.2f}"


def cells(row: dict[str, Any]) -> str:
    shield = "–" if row["shield_rate"] is None else f"{100 * row['shield_rate']:.1f}"
    search = "" if row["search_mean_s"] is None else f" (search {row['search_mean_s']:.2f} s)"
    return (f"{row['episodes']} | {100 * row['success']:.1f} | {100 * row['static_collision']:.1f} | "
            f"{100 * row['patrol_collision']:.1f} | {clearance_cell(row['static'])} | {clearance_cell(row['patrol'])} | "
            f"{fmt(row['path_ratio_planner'])}{search} | {shield}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suites", nargs="*", default=["heldout", "moving"])
    known = conditions()
    parser.add_argument("--conditions", nargs="*", default=list(known))
    parser.add_argument("--fliers", nargs="*", default=list(FLIERS), choices=list(FLIERS))
    parser.add_argument("--checkpoint", default="generalist_distilled", help="a shipped name, checkpoint or run dir")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per map of the planner and the policy")
    parser.add_argument("--open-loop-episodes", type=int, default=20)
    parser.add_argument("--replan-episodes", type=int, default=4)
    parser.add_argument("--planner-episodes", type=int, default=4)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--section", default="robustness")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    unknown = sorted(set(args.conditions) - set(known))
    if unknown:
        raise SystemExit(f"--conditions {unknown}: not in {CONDITIONS_FILE.name} ({sorted(known)})")
    episodes = {"planner": args.episodes, "policy": args.episodes, "open_loop": args.open_loop_episodes,
                "replan": args.replan_episodes}
    jobs = [(s, c, f) for s in args.suites for c in args.conditions for f in args.fliers]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {job: pool.submit(fly, args.checkpoint, *job, episodes[job[2]], args.planner_episodes)
                   for job in jobs}
        rows = {job: future.result() for job, future in futures.items()}

    lines = [f"### {display_name(args.checkpoint)} and hybrid A* at each body radius and disturbance", "",
             "| suite | condition | flown by | episodes | success % | static hit % | patrol hit % | "
             "static clearance m (mean / p5 / min) | patrol clearance m (mean / p5 / min) | path / hybrid A* | "
             "shielded % |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for suite, condition, flier in jobs:
        lines.append(f"| {Path(suite).name} | {known[condition]['label']} | {FLIERS[flier]} | "
                     f"{cells(rows[(suite, condition, flier)])} |")
    lines += ["", "Episodes pooled over the suite's maps; clearance is the body's (distance to a surface less "
              "`uav_radius`), per episode its closest approach; path / hybrid A*: the flown length (to the goal "
              "circle's crossing) over the full-knowledge hybrid A*'s from the same heading, with the nominal model, "
              f"over the first {args.planner_episodes} successful episodes of each map. Hybrid A* open loop flies "
              f"{args.open_loop_episodes} and replanned {args.replan_episodes} episodes per map (search time in "
              "brackets: mean per search)."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
