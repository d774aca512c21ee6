"""How short is the path the geodesic cue points along? The field's own descent path on each map of a suite.

    python bench/field_paths.py [--suite heldout] [--fields 10:10:0.1 10:5:0.25 5:5:0.25] [--step 2] [--no-write]

The generalist observes the field's descent direction (``env.observation=sensor_geodesic``). Following it
exactly from the start, ``--step`` metres at a time, gives the path the cue suggests; its length against the
visibility-graph lower bound (``uav_rl.planners.visibility``, the bound ``benchmark`` reports) separates what the
cue costs from what the policy adds. A field is ``resolution:inflation:inflation_speed`` (``env.geodesic.*``;
the first is the generalist's default). A trace that has not reached the goal circle after 3 x the bound's
length is counted as stalled: it found a spurious minimum of the sampled field, or a ridge it cannot leave
(where the UAV's own cue reads zero or flips). Writes docs/RESULTS.md section field-paths-<suite>.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DOCS, write_section

from uav_rl.benchmark import suite_maps
from uav_rl.env.config import GeodesicConfig
from uav_rl.env.fields import descent, geodesic_field
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.planners.visibility import visibility_lower_bound

CAP = 3000.0  # env.geodesic.cap's default


def parse_field(text: str) -> GeodesicConfig:
    try:
        resolution, inflation, speed = (float(part) for part in text.split(":"))
    except ValueError:
        raise SystemExit(f"--fields {text!r}: expected resolution:inflation:inflation_speed, e.g. 10:10:0.1") from None
    config = GeodesicConfig(resolution=resolution, inflation=inflation, inflation_speed=speed)
    config.validate()
    return config


def field_path(spec: MapSpec, config: GeodesicConfig, step: float, limit: float) -> float | None:
    """Length of the descent path from the start to the goal circle, or None if it stalls before ``limit`` m."""
    circles = torch.tensor(spec.circles or [(1e6, 1e6, 0.0)], dtype=torch.float32)[None]
    boxes = torch.tensor(spec.rectangles or [(1e6, 1e6, 1e6, 1e6)], dtype=torch.float32)[None]
    goal = torch.tensor([spec.goal], dtype=torch.float32)
    (x_lo, x_hi), (y_lo, y_hi) = spec.bounds
    bounds = torch.tensor([[x_lo, y_lo, x_hi, y_hi]], dtype=torch.float32)
    field = geodesic_field(circles, boxes, goal, torch.tensor([[spec.goal_radius]]), bounds, config)
    point, length = torch.tensor([spec.start], dtype=torch.float32), 0.0
    while length < limit:
        if torch.linalg.vector_norm(point - goal) <= spec.goal_radius:
            return length
        _, direction = descent(field, point, cap=CAP)
        if not direction.any():
            return None
        point, length = point + step * direction, length + step
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="heldout", help="a suite of uav_rl/benchmarks or a folder of map files")
    parser.add_argument("--fields", nargs="+", default=["10:10:0.1", "10:5:0.1", "10:5:0.25", "5:10:0.1", "5:5:0.1", "5:5:0.25"])
    parser.add_argument("--step", type=float, default=2.0, help="metres per tracing step")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    maps = [load_map(path) for path in suite_maps(args.suite)]
    bounds = [visibility_lower_bound(spec).length for spec in maps]
    tiers = sorted({spec.name.split("_", 1)[-1] for spec in maps})
    lines = [f"### The field's own descent path on `{args.suite}` ({len(maps)} maps): length / visibility lower bound",
             "",
             "| field (resolution : margin : front speed) | mean | " + " | ".join(tiers) + " | worst | stalled |",
             "|---|---|" + "---|" * len(tiers) + "---|---|"]
    for text in args.fields:
        config = parse_field(text)
        ratios: dict[str, float | None] = {}
        for spec, bound in zip(maps, bounds, strict=True):
            length = field_path(spec, config, args.step, 3 * bound)
            ratios[spec.name] = None if length is None else length / bound
        done = {name: r for name, r in ratios.items() if r is not None}
        stalled = sorted(name for name, r in ratios.items() if r is None)
        per_tier = []
        for tier in tiers:
            values = [r for name, r in done.items() if name.endswith(tier)]
            per_tier.append(f"{statistics.fmean(values):.3f}" if values else "-")
        worst = max(done, key=done.get)
        lines.append(f"| {text} | {statistics.fmean(done.values()):.3f} | " + " | ".join(per_tier)
                     + f" | {done[worst]:.3f} ({worst}) | {len(stalled)}{': ' + ', '.join(stalled) if stalled else ''} |")
        print(lines[-1], flush=True)
    lines += ["", f"Means over the maps whose trace reached the goal; {args.step:g} m tracing steps, the descent of "
              "`uav_rl.env.fields.descent` (what the UAV observes), from the start, heading ignored (so is it in the bound)."]
    if not args.no_write:
        write_section(f"field-paths-{Path(args.suite).name}", "\n".join(lines), path=DOCS / "RESULTS.md")


if __name__ == "__main__":
    main()
