"""How short is the path the geodesic cue points along? The field's own descent path on each map of a suite.

    python -m bench.study.field_paths [--suite heldout] [--fields 10:10:0.1 10:5:0.25 5:5:0.25] [--step 2] [--no-write]

The generalist observes the field's descent direction (``env.observation=sensor_geodesic``). Following it
exactly from the start, ``--step`` metres at a time, gives the path the cue suggests; its length against the
visibility-graph lower bound (``uav_rl.planners.visibility``, the bound ``benchmark`` reports) separates what the
cue costs from what the policy adds. A field is ``resolution:inflation:inflation_speed`` (``env.geodesic.*``;
the first is the generalist's default). Where the direction flips across a ridge of the sampled field (the UAV's
own cue flips there too) the trace follows the mean of the two directions, as a UAV with momentum would; it stalls
where the direction vanishes or after 3 x the bound's length, and the means are over the maps that every field's
trace brought to the goal. Writes section field-paths-<suite> on the docs page that holds it (a new one on
docs/studies/generalist.md).
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import torch

from bench.common import STUDIES, write_section
from uav_rl.benchmark import suite_maps
from uav_rl.env.config import GeodesicConfig
from uav_rl.env.fields import descent, geodesic_field
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.planners.visibility import visibility_lower_bound

PAGE = STUDIES / "generalist.md"
"""Where this module's section goes when no docs page holds it yet."""


def parse_field(text: str) -> GeodesicConfig:
    try:
        resolution, inflation, speed = (float(part) for part in text.split(":"))
    except ValueError:
        raise SystemExit(f"--fields {text!r}: expected resolution:inflation:inflation_speed, e.g. 10:10:0.1") from None
    config = GeodesicConfig(resolution=resolution, inflation=inflation, inflation_speed=speed)
    config.validate()
    return config


def field_path(spec: MapSpec, config: GeodesicConfig, step: float, limit: float) -> float | None:
    """Length of the descent path from the start to the goal circle; None if it stalls (the direction vanishes,
    or flips straight back) or runs past ``limit`` m. Where the direction flips by more than 90 degrees (a ridge of
    the sampled field), the trace follows the mean of the new and the previous direction."""
    circles = torch.tensor(spec.circles or [(1e6, 1e6, 0.0)], dtype=torch.float32)[None]
    boxes = torch.tensor(spec.rectangles or [(1e6, 1e6, 1e6, 1e6)], dtype=torch.float32)[None]
    goal = torch.tensor([spec.goal], dtype=torch.float32)
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    bounds = torch.tensor([[x_lo, y_lo, x_hi, y_hi]], dtype=torch.float32)
    field = geodesic_field(circles, boxes, goal, torch.tensor([[spec.goal_radius]]), bounds, config)
    point, length = torch.tensor([spec.start], dtype=torch.float32), 0.0
    previous = torch.zeros(1, 2)
    while length < limit:
        if torch.linalg.vector_norm(point - goal) <= spec.goal_radius:
            return length
        _, direction = descent(field, point, cap=config.cap)
        if (direction * previous).sum() < 0:
            # The cue flipped: the trace crossed a ridge of the sampled field. Walk along it, as a UAV with
            # momentum would: the mean of the two directions keeps the component they share.
            direction = direction + previous
            direction = direction / torch.linalg.vector_norm(direction).clamp(min=1e-6)
        if torch.linalg.vector_norm(direction) < 0.5:
            return None
        point, length, previous = point + step * direction, length + step, direction
    return None


def tier_of(name: str) -> str:
    """``07_medium`` -> ``medium``; a map without a numbered tier (``mixed``) is its own."""
    head, _, tail = name.partition("_")
    return tail if head.isdigit() and tail else name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="heldout", help="a suite of uav_rl/benchmarks or a folder of map files")
    parser.add_argument("--fields", nargs="+", default=["10:10:0.1", "10:5:0.1", "10:5:0.25", "5:10:0.1", "5:5:0.1", "5:5:0.25"])
    parser.add_argument("--step", type=float, default=2.0, help="metres per tracing step")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    maps = [load_map(path) for path in suite_maps(args.suite)]
    bounds = {spec.name: visibility_lower_bound(spec).length for spec in maps}
    ratios: dict[str, dict[str, float | None]] = {}
    for text in args.fields:
        config = parse_field(text)
        ratios[text] = {}
        for spec in maps:
            length = field_path(spec, config, args.step, 3 * bounds[spec.name])
            ratios[text][spec.name] = None if length is None else length / bounds[spec.name]
        print(text, {name: None if r is None else round(r, 3) for name, r in ratios[text].items()}, flush=True)
    # Every mean over the same maps: those that every field's trace brought to the goal.
    common = [spec.name for spec in maps if all(ratios[text][spec.name] is not None for text in args.fields)]
    tiers = sorted({tier_of(name) for name in common})
    counts = {tier: sum(tier_of(name) == tier for name in common) for tier in tiers}
    lines = [f"### The field's own descent path on `{args.suite}`: length / visibility lower bound, over the "
             f"{len(common)} of {len(maps)} maps that every field's trace brought to the goal",
             "",
             "| field (resolution : margin : front speed) | mean | "
             + " | ".join(f"{tier} ({counts[tier]})" for tier in tiers) + " | worst | stalled |",
             "|---|---|" + "---|" * len(tiers) + "---|---|"]
    for text in args.fields:
        row = {name: ratios[text][name] for name in common}
        stalled = sorted(name for name, r in ratios[text].items() if r is None)
        if not row:
            lines.append(f"| {text} | - |" + " - |" * len(tiers) + f" - | {len(stalled)} |")
            continue
        per_tier = [statistics.fmean(r for name, r in row.items() if tier_of(name) == tier) for tier in tiers]
        worst = max(row, key=lambda name: row[name])
        lines.append(f"| {text} | {statistics.fmean(row.values()):.3f} | " + " | ".join(f"{v:.3f}" for v in per_tier)
                     + f" | {row[worst]:.3f} ({worst}) | {len(stalled)}{': ' + ', '.join(stalled) if stalled else ''} |")
    lines += ["", f"{args.step:g} m tracing steps along the descent of `uav_rl.env.fields.descent` (what the UAV "
              "observes), from the start, heading ignored (so is it in the bound); across a ridge of the sampled "
              "field, where the direction flips, along the mean of the two directions. A trace stalls where the "
              "direction vanishes, or after 3x the bound."]
    print("\n".join(lines))
    if not args.no_write:
        write_section(f"field-paths-{Path(args.suite).name}", "\n".join(lines), path=PAGE)


if __name__ == "__main__":
    main()
