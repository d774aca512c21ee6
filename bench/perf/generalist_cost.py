"""What the generalist's training set costs: layout generation, the geodesic field, and the env step with it.

    python -m bench.perf.generalist_cost [--layouts 64] [--repeats 3]

Times (best of ``repeats``, one torch thread) the random-layout generator with the default and the
generalist ranges (``conf/env/random.yaml``), the fast-marching field per layout at 10 m and 5 m over the
bounds and on a random layout's window (what ``RandomPool`` marches), and
random-action env steps/s with the ``sensor`` and the ``sensor_geodesic`` observation (+ shaping) on a
fixed map and on random maps. Writes docs/PERFORMANCE.md section generalist-cost.
"""

from __future__ import annotations

import argparse
import time

import torch

from bench.common import bench_config, publish
from uav_rl.env import UAVEnv
from uav_rl.env.config import GeodesicConfig, RandomMapConfig
from uav_rl.env.fields import geodesic_field
from uav_rl.env.generator import random_layouts
from uav_rl.env.layouts import WINDOW_PAD

STEPS = 100  # env steps per timed rollout


def best_of(repeats: int, work) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--layouts", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    generalist = bench_config("env=random").env.random
    lines = ["| what | ms per layout |", "|---|---|"]
    for label, config in (("generator, default ranges", RandomMapConfig()), ("generator, generalist ranges", generalist)):
        seconds = best_of(args.repeats, lambda c=config: random_layouts(args.layouts, c, generator=torch.Generator().manual_seed(0)))
        lines.append(f"| {label} (batch of {args.layouts}, incl. the reachability flood fill) | "
                     f"{1000 * seconds / args.layouts:.2f} |")
    layouts = random_layouts(args.layouts, generalist, generator=torch.Generator().manual_seed(0))
    bounds, radius = torch.tensor([[-300.0, -300.0, 800.0, 800.0]]), torch.tensor([[12.0]])
    for resolution in (10.0, 5.0):
        config = GeodesicConfig(resolution=resolution)
        seconds = best_of(args.repeats, lambda c=config: geodesic_field(layouts.circles, layouts.rectangles,
                                                                         layouts.goal, radius, bounds, c))
        lines.append(f"| geodesic field, {resolution:g} m grid ({int(1100 / resolution)}² cells, scikit-fmm) | "
                     f"{1000 * seconds / args.layouts:.2f} |")
    side = generalist.goal_distance[1] + 2 * (generalist.margin + WINDOW_PAD)
    window = (layouts.goal / 2, side)  # around the start (0, 0) and the goal, as RandomPool marches it
    seconds = best_of(args.repeats, lambda: geodesic_field(layouts.circles, layouts.rectangles, layouts.goal, radius,
                                                           bounds, GeodesicConfig(), window=window))
    lines.append(f"| geodesic field, 10 m grid, {side:g} m window of a random layout ({int(side / 10)}² cells) | "
                 f"{1000 * seconds / args.layouts:.2f} |")
    lines += ["", "| env (random actions, partial resets) | N | sensor steps/s | sensor_geodesic + shaping steps/s | ratio |",
              "|---|---|---|---|---|"]
    cases = (("mixed", {}), ("random", {"random": generalist}),
             ("random, whole-bounds field", {"random": generalist, "geodesic": {"window": False}}))
    for label, extra in cases:
        map_name = label.split(",")[0]
        for n in (32, 1024):
            rates = []
            for observation, reward in (("sensor", {}), ("sensor_geodesic", {"shaping": "geodesic"})):
                env = UAVEnv(map_name, n, seed=0, observation=observation, reward=reward, **extra)
                env.rollout(10, break_when_any_done=False)
                seconds = best_of(args.repeats, lambda e=env: e.rollout(STEPS, break_when_any_done=False))
                rates.append(n * STEPS / seconds)
            lines.append(f"| {label} | {n} | {rates[0]:,.0f} | {rates[1]:,.0f} | {rates[1] / rates[0]:.2f} |")
    publish("generalist-cost", lines, write=not args.no_write)


if __name__ == "__main__":
    main()
