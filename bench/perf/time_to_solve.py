"""Wall seconds and frames until evaluation success first reaches 97.5 %, per seed, one job at a time.

    python -m bench.perf.time_to_solve [--algos fdppo ppo] [--env mixed] [--seeds 0 1 2 3 4] [--total-frames 100000]
    python -m bench.perf.time_to_solve --variant n128_t16 env.num_envs=128 --variant mb512 algo.minibatch_size=512

``--variant NAME OVERRIDE...`` (repeatable) trains each algo and seed once per variant, the Hydra overrides
applied on top of the defaults; the table gains a variant column and a per-variant median (section
time-to-solve-<env>-variants). Without it, the defaults alone.

Trains with the defaults (logger=none, progress off) in-process, reads each run's evaluations (every
eval.interval_frames, wall time included), and writes the per-seed table and medians to docs/PERFORMANCE.md.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
from pathlib import Path

from bench.common import bench_config, write_section
from uav_rl.train import Trainer


def run(algo: str, env: str, seed: int, total_frames: int, run_dir: Path, overrides: tuple[str, ...] = ()) -> dict:
    cfg = bench_config(f"algo={algo}", f"env={env}", f"seed={seed}", f"total_frames={total_frames}", *overrides)
    trainer = Trainer(cfg, run_dir)
    summary = trainer.run()
    target = cfg.eval.target_success
    hit = next((h for h in trainer.evaluator.history if h["success_rate"] >= target), None)
    # The seconds trained when that evaluation's result was in (its own flight included, as SB3's callback counts
    # it; an evaluation in the background process is known batches after its frame).
    seconds = round(trainer.result_times.get(hit["frames"], hit["wall_time_s"]), 2) if hit else None
    return {"seed": seed, "frames": hit["frames"] if hit else None, "seconds": seconds,
            "final_success": summary["success_rate"], "total_s": summary["wall_time_s"],
            "layout": summary["layout"]}


def parse_variants(raw: list[list[str]] | None) -> dict[str, tuple[str, ...]]:
    """``--variant NAME OVERRIDE...`` groups as {name: overrides}; none given: the defaults alone."""
    if not raw:
        return {"defaults": ()}
    variants = {}
    for name, *overrides in raw:
        if "=" in name:
            raise SystemExit(f"--variant {name}: the first word names the variant, the overrides follow it")
        variants[name] = tuple(overrides)
    return variants


def median_line(label: str, rows: list[dict]) -> str:
    solved = [r for r in rows if r["frames"] is not None]
    if len(solved) < len(rows):
        return f"{label}: {len(solved)}/{len(rows)} seeds reached 97.5 % (no median)"
    return (f"{label}: median {statistics.median(r['frames'] for r in rows):.0f} frames, "
            f"{statistics.median(r['seconds'] for r in rows):.1f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["fdppo", "ppo"])
    parser.add_argument("--env", default="mixed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--total-frames", type=int, default=100_000)
    parser.add_argument("--variant", nargs="+", action="append", metavar=("NAME", "OVERRIDE"),
                        help="a named set of Hydra overrides (repeatable); runs interleave over variants")
    parser.add_argument("--section", help="the docs/PERFORMANCE.md section to write (default: time-to-solve-ENV, "
                        "plus -variants with --variant)")
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    variants = parse_variants(args.variant)
    rows: dict[tuple[str, str], list[dict]] = {(v, a): [] for v in variants for a in args.algos}
    with tempfile.TemporaryDirectory() as tmp:
        # Seed-major, variants innermost: the machine's drift over the invocation falls on every variant alike.
        for seed in args.seeds:
            for algo in args.algos:
                for name, overrides in variants.items():
                    r = run(algo, args.env, seed, args.total_frames, Path(tmp) / f"{name}{algo}{seed}", overrides)
                    rows[name, algo].append(r)
                    print(f"{name} {algo} seed {seed}: {r}", flush=True)
    columns = "| algo | seed | frames to 97.5 % | wall s to 97.5 % (incl. evaluations) | final success % | wall s total |"
    head = ("| variant " if args.variant else "") + columns
    lines = [head, "|---" * head.count(" | ") + "|---|"]
    for (name, algo), runs in rows.items():
        for r in runs:
            lines.append(("| " + name + " " if args.variant else "") + f"| {algo} | {r['seed']} | {r['frames'] or '–'} "
                         f"| {r['seconds'] or '–'} | {100 * r['final_success']:.1f} | {r['total_s']:.1f} |")
    medians = [median_line(f"{algo}" + (f" {name}" if args.variant else ""), runs) for (name, algo), runs in rows.items()]
    what = "; ".join(f"{n}: {' '.join(o) or 'defaults'}" for n, o in variants.items()) if args.variant else "defaults"
    layouts = sorted({f"collector={r['layout']['collector']}, evaluations {r['layout']['evaluation']}"
                      for runs in rows.values() for r in runs})
    body = (f"### Time to solve `{args.env}` ({what}; evaluation of 200 episodes every 8192 frames)\n\n"
            + "\n".join(lines) + "\n\n" + "; ".join(medians) + f". Layout on this machine: {'; '.join(layouts)} "
            "(wall s: when the evaluation's result was in).")
    print(body)
    if not args.no_write:
        write_section(args.section or f"time-to-solve-{args.env}" + ("-variants" if args.variant else ""), body)


if __name__ == "__main__":
    main()
