"""Where training time goes: collector, advantage, update, evaluation, logging and checkpoint seconds.

    python -m bench.perf.train_phases [--algos fdppo ppo] [--env mixed] [--total-frames 100000] [--seed 0]

Trains with the defaults in-process (logger=none) and reads summary.json's ``phase_time_s``; writes
collector / update / end-to-end frames/s and the per-phase table to docs/PERFORMANCE.md (section
train-phases) and a stacked bar to docs/figures/train_phases.png.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from bench.common import DOCS, ONE_PROCESS, bench_config, write_section
from uav_rl.train import PHASES, Trainer


def run(algo: str, env: str, seed: int, total_frames: int, run_dir: Path) -> dict:
    cfg = bench_config(*ONE_PROCESS, f"algo={algo}", f"env={env}", f"seed={seed}", f"total_frames={total_frames}")
    return Trainer(cfg, run_dir).run()


def plot(rows: dict[str, dict], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6, 2.6))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    for i, summary in enumerate(rows.values()):
        left = 0.0
        for phase in PHASES:
            seconds = summary["phase_time_s"][phase]
            ax.barh(i, seconds, left=left, label=phase if i == 0 else None, color=f"C{PHASES.index(phase)}")
            left += seconds
    ax.set_yticks(range(len(rows)), list(rows))
    ax.set_xlabel("wall seconds")
    ax.legend(ncol=3, fontsize=8, loc="lower right")
    ax.set_title("training time by phase")
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", nargs="+", default=["fdppo", "ppo"])
    parser.add_argument("--env", default="mixed")
    parser.add_argument("--total-frames", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = {algo: run(algo, args.env, args.seed, args.total_frames, Path(tmp) / algo) for algo in args.algos}
    lines = ["| algo | frames | wall s | end-to-end frames/s | collector frames/s | update frames/s | "
             + " | ".join(f"{p} s (%)" for p in PHASES) + " |", "|---" * (6 + len(PHASES)) + "|"]
    for algo, s in rows.items():
        t = s["phase_time_s"]
        shares = " | ".join(f"{t[p]:.1f} ({100 * t[p] / s['wall_time_s']:.0f})" for p in PHASES)
        lines.append(f"| {algo} | {s['frames']:,} | {s['wall_time_s']:.1f} | {s['frames'] / s['wall_time_s']:,.0f} | "
                     f"{s['frames'] / t['collect']:,.0f} | {s['frames'] / t['update']:,.0f} | {shares} |")
    body = (f"### Training phases on `{args.env}` (defaults, seed {args.seed}, logger=none)\n\n" + "\n".join(lines)
            + "\n\n![training phases](figures/train_phases.png)")
    print(body)
    if not args.no_write:
        plot(rows, DOCS / "figures" / "train_phases.png")
        write_section(f"train-phases-{args.env}", body)


if __name__ == "__main__":
    main()
