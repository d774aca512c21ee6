"""What each setting of the refiner does: one policy on one suite inside the refiner, one setting changed at a time.

    python bench/refine_levers.py [--suite heldout] [--checkpoint generalist_shielded] [--slack 3]
                                  [--variants horizon=3 horizon=5 fan=33 continuations=9 field=5:5:0.25 ...]
                                  [--jobs 2] [--section refine-levers] [--no-write]

Each variant is the default refiner (``uav_rl.planners.shield.Refiner`` on ``REFINE_FIELD``) with one argument
changed: ``horizon``, ``margin``, ``fan`` or ``continuations`` (its constructor's), or
``field=resolution:inflation:speed``
(the field it plans on over a fixed map, ``env.geodesic.*`` meaning). ``default`` is the refiner as shipped and
``policy_field`` plans on the field the policy's env marches (its ``env.geodesic``). Flights are
``uav_rl.benchmark``'s (100 episodes per map, the first 4 successful ones against hybrid A*). Writes
docs/RESULTS.md section ``--section``.
"""

from __future__ import annotations

import argparse
import functools
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DOCS, write_section
from field_paths import parse_field

from uav_rl import build
from uav_rl.benchmark import benchmark_checkpoint, suite_maps
from uav_rl.checkpoint import resolve_checkpoint
from uav_rl.config import BenchmarkConfig
from uav_rl.env import layouts
from uav_rl.planners import shield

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


def apply(variant: str) -> None:
    """Change the refiner that ``build.policy_for`` builds in this process (a flying worker) as ``variant`` says."""
    if variant == "default":
        return
    if variant == "policy_field":  # a fixed map's field marched with the policy env's own settings
        marched = layouts.FixedLayout.planning_field
        layouts.FixedLayout.planning_field = lambda source, _: marched(source, source.config.geodesic)
        return
    key, value = parse_variant(variant)
    if key == "field":
        build.REFINE_FIELD = parse_field(value)
    else:
        build.Refiner = functools.partial(shield.Refiner, **{key: int(value)})


def fly(variant: str, suite: str, checkpoint: str, slack: float) -> dict[str, Any]:
    torch.set_num_threads(1)
    apply(variant)
    cfg = BenchmarkConfig(episodes=100, planner_episodes=4, refine=True, refine_slack=slack)
    entry, _ = benchmark_checkpoint(resolve_checkpoint(checkpoint), suite_maps(suite), cfg, torch.device("cpu"))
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
    # A fresh process per variant: each changes the module it flies with.
    with ProcessPoolExecutor(max_workers=args.jobs, max_tasks_per_child=1) as pool:
        futures = {v: pool.submit(fly, v, args.suite, args.checkpoint, args.slack) for v in args.variants}
        means = {v: f.result() for v, f in futures.items()}
    lines = [f"### The refiner's settings, one at a time: {args.checkpoint} on {Path(args.suite).name}, slack "
             f"{args.slack:g} m, 100 episodes per map", "",
             "| refiner | success % | maps ≥ 97.5 % | path / bound | path / hybrid A* | SPL | decisions changed |",
             "|---|---|---|---|---|---|---|"]
    for variant, m in means.items():
        lines.append(f"| {variant} | {100 * m['success_rate']:.2f} | {m['maps_at_97_5']} / {m['maps']} | "
                     f"{m['path_ratio_lower_bound']:.3f} | {m['path_ratio_planner']:.3f} | {m['spl']:.3f} | "
                     f"{100 * m['shield_rate']:.1f} % |")
    lines += ["", "default: horizon 4 (+ a margin of 1 decision for safety), fan 17 (+ the policy's rate), "
              "continuations 5, the field on 2.5 m cells with a 2.5 m margin at front speed 0.25 (`REFINE_FIELD`); policy_field: the field of the policy's own env "
              "settings; path / hybrid A* over the first 4 successful episodes of each map."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section(args.section, body, path=DOCS / "RESULTS.md")


if __name__ == "__main__":
    main()
