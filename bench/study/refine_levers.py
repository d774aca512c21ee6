"""What each setting of the refiner does: one policy on one suite inside the refiner, one setting changed at a time.

    python -m bench.study.refine_levers [--suite heldout] [--checkpoint generalist_shielded] [--slack 3]
        [--variants horizon=3 horizon=5 fan=33 continuations=9 field=5:5:0.25 ...]
        [--jobs 2] [--section refine-levers] [--no-write]

Each variant is the default refiner (``uav_rl.planners.shield.Refiner`` on ``REFINE_FIELD``) with one argument
changed: ``horizon``, ``margin``, ``fan`` or ``continuations`` (its constructor's), or
``field=resolution:inflation:speed`` (the field it plans on over a fixed map, ``env.geodesic.*`` meaning).
``default`` is the refiner as shipped and ``policy_field`` plans on the field the policy's env marches (its
``env.geodesic``). Each variant flies in a worker process of its own, whose ``uav_rl.flight.refiner_for`` it
replaces. Flights are ``uav_rl.benchmark``'s (100 episodes per map, the first 4 successful ones against hybrid A*).
Writes section ``--section`` on the docs page that holds it (a new one on docs/studies/planner.md).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import torch

from bench.common import STUDIES, display_name, publish
from bench.study.field_paths import parse_field
from uav_rl import flight
from uav_rl.benchmark import benchmark_checkpoint, suite_maps
from uav_rl.checkpoint import load_policy
from uav_rl.config import BenchmarkConfig
from uav_rl.env import UAVEnv
from uav_rl.planners import shield

PAGE = STUDIES / "planner.md"
"""Where this module's section goes when no docs page holds it yet."""

DEFAULT_VARIANTS = ["default", "margin=0", "horizon=3", "horizon=5", "fan=33", "continuations=9", "field=5:5:0.25",
                    "policy_field"]


def parse_variant(variant: str) -> tuple[str, str]:
    """``variant`` as (key, value); refused with one line unless it is one the module docstring names."""
    key, _, value = variant.partition("=")
    ok = (variant in ("default", "policy_field") or key == "field"
          or (key in ("horizon", "margin", "fan", "continuations") and value.isdigit()))
    if not ok:
        raise SystemExit(f"--variants {variant!r}: expected default, policy_field, horizon=N, margin=N, fan=N, "
                         "continuations=N or field=resolution:inflation:speed")
    if key == "field":
        parse_field(value)
    return key, value


def variant_refiner(variant: str) -> Callable[..., shield.Refiner]:
    """``uav_rl.flight.refiner_for`` as ``variant`` changes it: the same fields (a fixed map's marched for the
    refiner, a random pool's own), one setting of the refiner or of the fixed map's field changed."""
    key, value = ("default", "") if variant in ("default", "policy_field") else parse_variant(variant)
    marched = parse_field(value) if key == "field" else shield.REFINE_FIELD
    arguments = {key: int(value)} if key in ("horizon", "margin", "fan", "continuations") else {}

    def refiner_for(env: UAVEnv, *, slack: float) -> shield.Refiner:
        source = env.layout_source
        # policy_field: the fixed map's field with the policy env's own settings (a random pool has its own anyway)
        planned = source.planning_field(source.config.geodesic if variant == "policy_field" else marched)
        field = (lambda: source.field) if source.is_random else (lambda: planned)  # a pool's field changes in place
        return shield.Refiner(env.config, field, slack=slack, **arguments)
    return refiner_for


def fly(variant: str, suite: str, checkpoint: str, slack: float) -> dict[str, Any]:
    """One variant on one suite, in a worker process of its own (it replaces the refiner ``flight`` builds)."""
    torch.set_num_threads(1)
    if variant != "default":  # the shipped refiner_for itself, untouched
        flight.refiner_for = variant_refiner(variant)
    cfg = BenchmarkConfig(episodes=100, planner_episodes=4, refine=True, refine_slack=slack)
    entry, _ = benchmark_checkpoint(load_policy(checkpoint), suite_maps(suite), cfg, torch.device("cpu"))
    print(f"{variant}: {entry['mean']}", flush=True)
    return entry["mean"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="heldout")
    parser.add_argument("--checkpoint", default="generalist_shielded")
    parser.add_argument("--slack", type=float, default=3.0)
    parser.add_argument("--variants", nargs="+", default=DEFAULT_VARIANTS)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--section", default="refine-levers")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for variant in args.variants:  # refuse a bad variant before anything flies
        parse_variant(variant)
    # A fresh process per variant: each replaces flight.refiner_for in the process it flies in.
    with ProcessPoolExecutor(max_workers=args.jobs, max_tasks_per_child=1) as pool:
        futures = {v: pool.submit(fly, v, args.suite, args.checkpoint, args.slack) for v in args.variants}
        means = {v: f.result() for v, f in futures.items()}
    lines = [f"### The refiner's settings, one at a time: {display_name(args.checkpoint)} on {Path(args.suite).name}, slack "
             f"{args.slack:g} m, 100 episodes per map", "",
             "| refiner | success % | maps ≥ 97.5 % | path / bound | path / hybrid A* | SPL | decisions changed |",
             "|---|---|---|---|---|---|---|"]
    for variant, m in means.items():
        lines.append(f"| {variant} | {100 * m['success_rate']:.2f} | {m['maps_at_97_5']} / {m['maps']} | "
                     f"{m['path_ratio_lower_bound']:.3f} | {m['path_ratio_planner']:.3f} | {m['spl']:.3f} | "
                     f"{100 * m['shield_rate']:.1f} % |")
    lines += ["", "default: horizon 4 (+ a margin of 1 decision for safety), fan 17 (+ the policy's rate), "
              "continuations 5, the field on 2.5 m cells with a 2.5 m margin at front speed 0.25 (`REFINE_FIELD`); "
              "policy_field: the field of the policy's own env settings; path / hybrid A* over the first 4 successful episodes of each map."]
    publish(args.section, lines, write=not args.no_write, path=PAGE)


if __name__ == "__main__":
    main()
