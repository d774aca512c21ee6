"""Generate the frozen ``heldout`` benchmark suite (uav_rl/benchmarks/heldout/*.yaml) once, from fixed seeds.

    python bench/make_heldout.py [--force]

Four tiers of six maps, none of them ever used for training (seeds far from any training seed, and the
files are read only by ``uav_rl.benchmark``): sparse (0-5 obstacles), medium (6-11), dense (12-20) and traps
(a U-shape, a dead-end corridor or a wall with one gap on the way, plus a few obstacles). Goals lie 250-450 m
from the start in any direction the paper's bounds allow. Every map is checked reachable by the generator.
Also writes the ``paper`` suite (the three built-in maps) as files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import yaml

from uav_rl.env.config import RandomMapConfig
from uav_rl.env.generator import random_layouts
from uav_rl.env.maps import BUILTIN_MAPS, PAD_THRESHOLD, MapSpec

SUITES = Path(__file__).resolve().parents[1] / "uav_rl" / "benchmarks"
SEED_BASE = 7_000_000  # held-out seeds: training seeds are small integers
COMMON = {"goal_distance": (250.0, 450.0), "goal_angle": (0.0, 6.283185307179586)}
TIERS = {
    "sparse": RandomMapConfig(num_circles=(0, 4), num_rectangles=(0, 1), **COMMON),
    "medium": RandomMapConfig(num_circles=(4, 8), num_rectangles=(2, 3), **COMMON),
    "dense": RandomMapConfig(num_circles=(9, 14), num_rectangles=(3, 6), **COMMON),
    "trap": RandomMapConfig(num_circles=(0, 5), num_rectangles=(0, 2), num_structures=(1, 2), **COMMON),
}
PER_TIER = 6


def spec_of(layouts, index: int, name: str) -> MapSpec:
    return MapSpec(
        goal=tuple(round(v, 2) for v in layouts.goal[index].tolist()),
        circles=tuple(tuple(round(v, 2) for v in c) for c in layouts.circles[index].tolist() if c[2] > 0),
        rectangles=tuple(tuple(round(v, 2) for v in r) for r in layouts.rectangles[index].tolist()
                         if r[0] < PAD_THRESHOLD),
        name=name,
    )


def write(path: Path, spec: MapSpec, comment: str) -> None:
    path.write_text(f"# {comment}\n" + yaml.safe_dump(spec.to_dict(), sort_keys=False, default_flow_style=None))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="overwrite the frozen suite (changes the benchmark)")
    args = parser.parse_args()
    heldout = SUITES / "heldout"
    if any(heldout.glob("*.yaml")) and not args.force:
        print(f"error: {heldout} already holds the frozen suite; --force regenerates it", file=sys.stderr)
        return 2
    (SUITES / "paper").mkdir(parents=True, exist_ok=True)
    for name in ("simple", "mixed", "dense"):
        write(SUITES / "paper" / f"{name}.yaml", BUILTIN_MAPS[name], f"the paper's {name} map (uav_rl.env.maps)")
    heldout.mkdir(parents=True, exist_ok=True)
    number = 0
    for tier_index, (tier, config) in enumerate(TIERS.items()):
        layouts = random_layouts(PER_TIER, config, generator=torch.Generator().manual_seed(SEED_BASE + tier_index))
        for i in range(PER_TIER):
            name = f"{number:02d}_{tier}"
            spec = spec_of(layouts, i, name)
            write(heldout / f"{name}.yaml", spec, f"held-out map {name}: bench/make_heldout.py, seed "
                  f"{SEED_BASE + tier_index}, layout {i}; {len(spec.circles)} circles, {len(spec.rectangles)} boxes")
            number += 1
    print(f"wrote {number} held-out maps to {heldout} and 3 paper maps to {SUITES / 'paper'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
