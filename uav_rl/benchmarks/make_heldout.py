"""Generate the frozen ``heldout`` and ``moving`` benchmark suites (uav_rl/benchmarks/<suite>/*.yaml) once.

    python -m uav_rl.benchmarks.make_heldout [--suite heldout|moving] [--force]
    python -m uav_rl.benchmarks.make_heldout --out DIR --seed-base 9000000 --per-tier 12   # a fresh suite

Four tiers of six maps, none of them ever used for training (seeds far from any training seed, and the
files are read only by ``uav_rl.benchmark``): sparse (0-5 obstacles), medium (6-11), dense (12-20) and traps
(a U-shape, a dead-end corridor or a wall with one gap on the way, plus a few obstacles). Goals lie 250-450 m
from the start in any direction the paper's bounds allow. Every map is checked reachable by the generator.
Also writes the ``paper`` suite (the three built-in maps) as files.

The ``moving`` suite: the two built-in patrol maps (mixed_moving, dense_moving) and 12 generated ones in three
tiers of four (sparse, medium, trap static layouts), each with 2-5 patrols at 3-10 m/s across the start-goal
line (``uav_rl.env.generator.random_patrols``), from seeds of their own.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import yaml

from uav_rl.env.config import RandomMapConfig
from uav_rl.env.generator import random_layouts, random_patrols
from uav_rl.env.maps import BUILTIN_MAPS, PAD_THRESHOLD, MapError, MapSpec, MovingObstacle, validate_map
from uav_rl.env.moving import moving_specs

SUITES = Path(__file__).resolve().parent
"""The suites' folders: this module lives beside the files it writes."""
GENERATOR = "python -m uav_rl.benchmarks.make_heldout"
"""How each generated file's first line names what wrote it."""
SEED_BASE = 7_000_000  # held-out seeds: training seeds are small integers
COMMON = {"goal_distance": (250.0, 450.0), "goal_angle": (0.0, 6.283185307179586)}
TIERS = {
    "sparse": RandomMapConfig(num_circles=(0, 4), num_rectangles=(0, 1), **COMMON),
    "medium": RandomMapConfig(num_circles=(4, 8), num_rectangles=(2, 3), **COMMON),
    "dense": RandomMapConfig(num_circles=(9, 14), num_rectangles=(3, 6), **COMMON),
    "trap": RandomMapConfig(num_circles=(0, 5), num_rectangles=(0, 2), num_structures=(1, 2), **COMMON),
}
PER_TIER = 6
MOVING_SEED_BASE = 8_000_000
PATROLS = {"num_moving": (2, 5), "moving_speed": (3.0, 10.0), "moving_radius": (8.0, 14.0)}
MOVING_TIERS = {
    "patrols_sparse": RandomMapConfig(num_circles=(0, 4), num_rectangles=(0, 1), **COMMON, **PATROLS),
    "patrols_medium": RandomMapConfig(num_circles=(4, 8), num_rectangles=(2, 3), **COMMON, **PATROLS),
    "patrols_trap": RandomMapConfig(num_circles=(0, 4), num_rectangles=(0, 2), num_structures=(1, 2), **COMMON,
                                    **PATROLS),
}
MOVING_PER_TIER = 4


def spec_of(layouts, index: int, name: str) -> MapSpec:
    return MapSpec(
        goal=tuple(round(v, 2) for v in layouts.goal[index].tolist()),
        circles=tuple(tuple(round(v, 2) for v in c) for c in layouts.circles[index].tolist() if c[2] > 0),
        rectangles=tuple(tuple(round(v, 2) for v in r) for r in layouts.rectangles[index].tolist()
                         if r[0] < PAD_THRESHOLD),
        name=name,
    )


def rounded(patrol: MovingObstacle) -> MovingObstacle:
    return MovingObstacle(radius=round(patrol.radius, 2), speed=round(patrol.speed, 2),
                          waypoints=tuple((round(x, 2), round(y, 2)) for x, y in patrol.waypoints),
                          offset=round(patrol.offset, 2), mode=patrol.mode)


def moving_suite(folder: Path) -> int:
    """Write the moving suite; returns the number of maps."""
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("mixed_moving", "dense_moving"):
        write(folder / f"{name}.yaml", BUILTIN_MAPS[name], f"the built-in {name} map (uav_rl.env.maps)")
    number = 2
    for tier_index, (tier, config) in enumerate(MOVING_TIERS.items()):
        generator = torch.Generator().manual_seed(MOVING_SEED_BASE + tier_index)
        layouts = random_layouts(4 * MOVING_PER_TIER, config, generator=generator)
        patrols = random_patrols(layouts.goal, 12.0, config, generator=generator)
        written = 0
        for i in range(4 * MOVING_PER_TIER):
            spec = spec_of(layouts, i, f"{number:02d}_{tier}")
            moving = tuple(rounded(p) for p in moving_specs(patrols, i))
            if len(moving) < 2:
                continue
            spec = MapSpec(**{**vars(spec), "moving": moving})
            try:
                validate_map(spec)
            except MapError:
                continue
            write(folder / f"{spec.name}.yaml", spec, f"moving map {spec.name}: {GENERATOR} --suite moving, "
                  f"seed {MOVING_SEED_BASE + tier_index}, layout {i}; {len(spec.circles)} circles, "
                  f"{len(spec.rectangles)} boxes, {len(moving)} patrols")
            number, written = number + 1, written + 1
            if written == MOVING_PER_TIER:
                break
    return number


def write(path: Path, spec: MapSpec, comment: str) -> None:
    path.write_text(f"# {comment}\n" + yaml.safe_dump(spec.to_dict(), sort_keys=False, default_flow_style=None))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", action="store_true", help="overwrite the frozen suite (changes the benchmark)")
    parser.add_argument("--suite", choices=("heldout", "moving"), default="heldout")
    parser.add_argument("--out", type=Path, help="heldout: write the maps here instead (a confirmation suite "
                        "from other seeds, never committed, for a model selected on the frozen one)")
    parser.add_argument("--seed-base", type=int, default=SEED_BASE, help="heldout: seed of the first tier")
    parser.add_argument("--per-tier", type=int, default=PER_TIER, help="heldout: maps per tier")
    args = parser.parse_args()
    if args.suite == "moving":
        folder = SUITES / "moving"
        if any(folder.glob("*.yaml")) and not args.force:
            print(f"error: {folder} already holds the frozen suite; --force regenerates it", file=sys.stderr)
            return 2
        print(f"wrote {moving_suite(folder)} moving maps to {folder}")
        return 0
    heldout = args.out or SUITES / "heldout"
    if any(heldout.glob("*.yaml")) and not args.force:
        print(f"error: {heldout} already holds a suite; --force regenerates it", file=sys.stderr)
        return 2
    if args.out is None:
        (SUITES / "paper").mkdir(parents=True, exist_ok=True)
        for name in ("simple", "mixed", "dense"):
            write(SUITES / "paper" / f"{name}.yaml", BUILTIN_MAPS[name], f"the paper's {name} map (uav_rl.env.maps)")
    heldout.mkdir(parents=True, exist_ok=True)
    number = 0
    for tier_index, (tier, config) in enumerate(TIERS.items()):
        seed = args.seed_base + tier_index
        layouts = random_layouts(args.per_tier, config, generator=torch.Generator().manual_seed(seed))
        for i in range(args.per_tier):
            name = f"{number:02d}_{tier}"
            spec = spec_of(layouts, i, name)
            write(heldout / f"{name}.yaml", spec, f"held-out map {name}: {GENERATOR}, seed "
                  f"{seed}, layout {i}; {len(spec.circles)} circles, {len(spec.rectangles)} boxes")
            number += 1
    print(f"wrote {number} held-out maps to {heldout}" + ("" if args.out else f" and 3 paper maps to {SUITES / 'paper'}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
