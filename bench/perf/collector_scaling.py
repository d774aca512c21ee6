"""Training frames/s against collector workers: collector=single, multi_sync and ray with 1 and 2 workers.

    python -m bench.perf.collector_scaling [--frames 65536] [--rounds 2] [OVERRIDE ...]

Our PPO with the defaults (plus OVERRIDEs), no evaluations, the same frames per runner; runners interleave over
``--rounds`` and the best round is reported. The ray runners (a local Ray instance, started inside each run) need
the cluster extra and are left out without it. On this 2-core machine two workers and the learner share two
cores, so what scales is only the overlap the machine allows; anything said about more cores is extrapolation.
Writes docs/PERFORMANCE.md (section collector-scaling).
"""

from __future__ import annotations

import argparse
import importlib.util

import torch

from bench.common import bench_config, write_section
from bench.perf.throughput import PHASES, ours


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=65_536)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    torch.set_num_threads(1)
    common = ("algo=ppo", f"total_frames={args.frames}", "eval.interval_frames=1000000000", "eval.episodes=1",
              "checkpoint.interval_frames=1000000000", *args.overrides)
    runners = {"single": bench_config(*common),
               "multi_sync, 1 worker": bench_config(*common, "collector=multi_sync", "collector.num_workers=1"),
               "multi_sync, 2 workers": bench_config(*common, "collector=multi_sync", "collector.num_workers=2")}
    if importlib.util.find_spec("ray") is not None:
        for workers in (1, 2):
            runners[f"ray, {workers} worker{'s' * (workers > 1)}"] = bench_config(
                *common, "collector=ray", f"collector.num_workers={workers}")
    best: dict[str, dict[str, float]] = {}
    for round_ in range(args.rounds):
        for name, cfg in runners.items():
            result = ours(cfg)
            result["total"] = sum(result[p] for p in (*PHASES, "other"))
            print(f"round {round_}: {name}: {result['frames'] / result['total']:,.0f} frames/s", flush=True)
            if name not in best or result["total"] < best[name]["total"]:
                best[name] = result
    base = best["single"]["frames"] / best["single"]["total"]
    lines = ["| collector | frames/s | / single | collect ms/frame | update ms/frame |", "|---|---|---|---|---|"]
    for name, r in best.items():
        fps = r["frames"] / r["total"]
        lines.append(f"| {name} | {fps:,.0f} | {fps / base:.2f}x | {1e3 * r['collect'] / r['frames']:.3f} | "
                     f"{1e3 * r['update'] / r['frames']:.3f} |")
    cfg = runners["single"]
    body = (f"### Collector workers (ppo on `{cfg.env.map}`, N = {cfg.env.num_envs} in all, {args.frames:,} frames, best of "
            f"{args.rounds} interleaved rounds)\n\n" + "\n".join(lines) + "\n\nCollection and update alternate "
            "(a synchronous collector): workers can only speed up the collect phase, and here they share the "
            "machine's 2 cores with the learner. The times are the trainer's phases, so starting Ray and its actors "
            "(in the trainer's construction) is not in them; anything said about more cores is extrapolation "
            "from these rows.")
    print(body)
    if not args.no_write:
        write_section("collector-scaling", body)


if __name__ == "__main__":
    main()
