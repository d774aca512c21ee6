"""One sweep, timed on each Hydra launcher: joblib against a local Ray instance (and submitit's local executor).

    python -m bench.perf.sweep_launchers [--launchers joblib ray submitit_local] [--jobs 2] [--no-write] [OVERRIDE ...]

The sweep is the first four cells of the study's ablation stage (FD-PPO on mixed, k = 2, 3 x seeds 0, 1, geometric
weights, shared critic, 65k frames), the same overrides on every launcher, run one launcher after the other. Per
launcher: the wall time of the whole ``python -m uav_rl.train -m ...`` command (the launcher's start-up
included), the summed training time of its jobs (their summary.json ``wall_time_s``) and what the launcher adds.
The time of the full ablation (54 runs) on this machine is extrapolated from the measured per-job time, and
labelled so. Writes docs/PERFORMANCE.md (section sweep-launchers).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.common import ROOT, write_section
from bench.study.run import launcher_overrides
from bench.study.stages import STAGES

SWEEP = ["env=mixed", "algo=fdppo", "algo.fd.k=2,3", "algo.fd.weights=geometric", "algo.fd.critic_heads=shared",
         "seed=0,1", "total_frames=65536", "logger=csv", "progress=false"]


def timed_sweep(launcher: str, jobs: int, overrides: list[str], root: Path) -> dict[str, float]:
    """Run the sweep on ``launcher``; wall time, summed job time and job count."""
    sweep = root / launcher
    command = [sys.executable, "-m", "uav_rl.train", "-m", *launcher_overrides(launcher, jobs), *overrides,
               f"hydra.sweep.dir={sweep}", "hydra.sweep.subdir=${hydra.job.num}"]
    start = time.perf_counter()
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"error: the {launcher} sweep failed (exit {result.returncode}):\n{result.stderr[-2000:]}")
    summaries = [json.loads(p.read_text()) for p in sweep.rglob("summary.json")]
    return {"wall": wall, "jobs": len(summaries), "train": sum(s["wall_time_s"] for s in summaries)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--launchers", nargs="+", default=["joblib", "ray"],
                        choices=["joblib", "ray", "submitit_local"])
    parser.add_argument("--jobs", type=int, default=2, help="jobs at a time on every launcher")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("overrides", nargs="*", help="appended to the sweep's overrides")
    args = parser.parse_args()
    overrides = [*SWEEP, *args.overrides]
    results = {}
    with tempfile.TemporaryDirectory(prefix="sweep-launchers-") as tmp:
        for launcher in args.launchers:
            results[launcher] = timed_sweep(launcher, args.jobs, overrides, Path(tmp))
            r = results[launcher]
            print(f"{launcher}: {r['jobs']} jobs in {r['wall']:.1f} s (jobs' own training {r['train']:.1f} s)", flush=True)
    ablation = STAGES["ablation"].runs
    lines = ["| launcher | jobs | sweep wall s | jobs' training s (sum) | wall per job s | / joblib | "
             f"ablation ({ablation} runs) extrapolated min |", "|---|---|---|---|---|---|---|"]
    base = results.get("joblib", next(iter(results.values())))
    for launcher, r in results.items():
        per_job = r["wall"] / r["jobs"]
        lines.append(f"| {launcher} | {r['jobs']:.0f} | {r['wall']:.1f} | {r['train']:.1f} | {per_job:.1f} | "
                     f"{r['wall'] / base['wall']:.2f}x | {ablation * per_job / 60:.0f} |")
    body = (f"### One sweep on each launcher ({args.jobs} jobs at a time)\n\n"
            f"Sweep: `python -m uav_rl.train -m {' '.join(overrides)}` plus each launcher's overrides "
            "(`python -m bench.study --launcher`), the launchers one after the other.\n\n" + "\n".join(lines) +
            f"\n\nThe last column is an extrapolation, not a measurement: the measured wall time per job times the "
            f"{ablation} runs of the ablation stage (its jobs train for the same 65k frames), with the same "
            f"{args.jobs} jobs at a time. Jobs on a cluster would run more at a time; nothing here measures that.")
    print(body)
    if not args.no_write:
        write_section("sweep-launchers", body)


if __name__ == "__main__":
    main()
