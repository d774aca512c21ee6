"""Wall seconds and frames until evaluation success first reaches 97.5 %, per seed, one job at a time.

    python bench/time_to_solve.py [--algos fdppo ppo] [--env mixed] [--seeds 0 1 2 3 4] [--total-frames 100000]

Trains with the defaults (logger=none, progress off) in-process, reads each run's evaluations (every
eval.interval_frames, wall time included), and writes the per-seed table and medians to docs/PERFORMANCE.md.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import bench_config, write_section

from uav_rl.train import Trainer


def run(algo: str, env: str, seed: int, total_frames: int, run_dir: Path) -> dict:
    cfg = bench_config(f"algo={algo}", f"env={env}", f"seed={seed}", f"total_frames={total_frames}")
    trainer = Trainer(cfg, run_dir)
    summary = trainer.run()
    target = cfg.eval.target_success
    hit = next((h for h in trainer.history if h["success_rate"] >= target), None)
    return {"seed": seed, "frames": hit["frames"] if hit else None, "seconds": hit["wall_time_s"] if hit else None,
            "final_success": summary["success_rate"], "total_s": summary["wall_time_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["fdppo", "ppo"])
    parser.add_argument("--env", default="mixed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--total-frames", type=int, default=100_000)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    lines = ["| algo | seed | frames to 97.5 % | wall s to 97.5 % (incl. evaluations) | final success % | wall s total |",
             "|---|---|---|---|---|---|"]
    medians = []
    with tempfile.TemporaryDirectory() as tmp:
        for algo in args.algos:
            rows = [run(algo, args.env, seed, args.total_frames, Path(tmp) / f"{algo}{seed}") for seed in args.seeds]
            for r in rows:
                lines.append(f"| {algo} | {r['seed']} | {r['frames'] or '–'} | {r['seconds'] or '–'} | "
                             f"{100 * r['final_success']:.1f} | {r['total_s']:.1f} |")
                print(lines[-1], flush=True)
            solved = [r for r in rows if r["frames"] is not None]
            if len(solved) == len(rows):
                medians.append(f"{algo}: median {statistics.median(r['frames'] for r in rows):.0f} frames, "
                               f"{statistics.median(r['seconds'] for r in rows):.1f} s")
            else:
                medians.append(f"{algo}: {len(solved)}/{len(rows)} seeds reached 97.5 % (no median)")
    body = (f"### Time to solve `{args.env}` (defaults, evaluation of 200 episodes every 8192 frames)\n\n"
            + "\n".join(lines) + "\n\n" + "; ".join(medians) + ".")
    print(body)
    if not args.no_write:
        write_section(f"time-to-solve-{args.env}", body)


if __name__ == "__main__":
    main()
