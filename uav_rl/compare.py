"""``python -m uav_rl.compare DIR [DIR ...] [--plot FILE]``: runs -> tables with 95 % bootstrap CIs.

A DIR is a run dir (holding ``summary.json``) or any folder above run dirs (a multirun sweep). Runs are
grouped by their Hydra overrides other than ``seed`` (and bookkeeping keys such as ``logger``); each group
gives one row: seeds, success rate mean [95 % bootstrap CI], IQM, path length, average reward and the
median of frames_to_target.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

IGNORED_OVERRIDES = ("seed", "logger", "progress", "device", "num_threads", "hydra", "checkpoint")
BOOTSTRAP_SAMPLES = 10_000


@dataclass
class Run:
    path: Path
    summary: dict[str, Any]
    overrides: list[str]
    evaluations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def group(self) -> str:
        kept = [o for o in self.overrides if o.lstrip("+~").split("=", 1)[0].split(".")[0] not in IGNORED_OVERRIDES
                and not o.lstrip("+~").startswith("hydra")]
        base = f"{self.summary.get('algo')} on {self.summary.get('env')}"
        # `algo=ppo` is already in the name; `algo=ppo_paper` (same algo.name, other preset) is not.
        named = {f"algo={self.summary.get('algo')}", f"env={self.summary.get('env')}"}
        extra = [o for o in kept if o not in named]
        return base + (f" ({', '.join(sorted(extra))})" if extra else "")


def find_runs(paths: list[Path]) -> list[Run]:
    """Every run dir under ``paths`` (a dir with summary.json), sorted by path."""
    runs = []
    for root in paths:
        if not root.exists():
            raise FileNotFoundError(f"{root}: no such directory")
        candidates = [root] if (root / "summary.json").is_file() else sorted(p.parent for p in root.rglob("summary.json"))
        for run_dir in candidates:
            overrides_file = run_dir / ".hydra" / "overrides.yaml"
            overrides = yaml.safe_load(overrides_file.read_text()) if overrides_file.is_file() else []
            evaluations_file = run_dir / "evaluations.json"
            if evaluations_file.is_file():
                evaluations = json.loads(evaluations_file.read_text())["evaluations"]
            else:
                evaluations = _evaluations_from_csv(run_dir)
            runs.append(Run(run_dir, json.loads((run_dir / "summary.json").read_text()), overrides or [], evaluations))
    return runs


def _evaluations_from_csv(run_dir: Path) -> list[dict[str, Any]]:
    """Evaluation history from a csv logger's ``scalars/eval/*.csv`` (runs without evaluations.json)."""
    columns: dict[str, dict[int, float]] = {}
    for key in ("success_rate", "average_reward"):
        for csv in run_dir.glob(f"logs/*/scalars/eval/{key}.csv"):
            rows = (line.split(",") for line in csv.read_text().splitlines() if line.strip())
            columns[key] = {int(float(step)): float(value) for step, value in rows}
    if len(columns) < 2:
        return []
    frames = sorted(set(columns["success_rate"]) & set(columns["average_reward"]))
    return [{"frames": f, "success_rate": columns["success_rate"][f], "average_reward": columns["average_reward"][f]}
            for f in frames]


def bootstrap_ci(values: np.ndarray, *, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean (resampling seeds); a single value gives (v, v)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return (float(values.mean()), float(values.mean())) if len(values) else (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(BOOTSTRAP_SAMPLES, len(values)), replace=True).mean(axis=1)
    low, high = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def iqm(values: np.ndarray) -> float:
    """Interquartile mean: the mean of the middle 50 % (Agarwal et al., 2021), interpolating partial runs."""
    values = np.sort(np.asarray(values, dtype=float))
    n = len(values)
    if n == 0:
        return math.nan
    # Weight each sorted value by its overlap with the quantile range [0.25 n, 0.75 n].
    edges = np.arange(n + 1)
    weights = np.clip(np.minimum(edges[1:], 0.75 * n) - np.maximum(edges[:-1], 0.25 * n), 0, None)
    return float((values * weights).sum() / weights.sum())


def _fmt(value: float | None, digits: int = 1) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def group_rows(runs: list[Run]) -> list[dict[str, Any]]:
    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        groups[run.group].append(run)
    rows = []
    for name, members in sorted(groups.items()):
        success = np.array([r.summary["success_rate"] for r in members]) * 100
        paths = [r.summary["path_length"] for r in members if r.summary.get("path_length") is not None]
        rewards = np.array([r.summary["average_reward"] for r in members])
        targets = [r.summary.get("frames_to_target") for r in members]
        reached = [t for t in targets if t is not None]
        rows.append({
            "group": name,
            "seeds": sorted(r.summary.get("seed") for r in members),
            "success_mean": float(success.mean()),
            "success_ci": bootstrap_ci(success),
            "success_iqm": iqm(success),
            "path_length": float(np.mean(paths)) if paths else None,
            "path_length_ci": bootstrap_ci(np.array(paths)) if paths else None,
            "average_reward": float(rewards.mean()),
            "reward_ci": bootstrap_ci(rewards),
            "frames_to_target_median": float(np.median(reached)) if len(reached) == len(targets) else None,
            "reached_target": f"{len(reached)}/{len(targets)}",
            "wall_time_s_median": float(np.median([r.summary.get("wall_time_s", math.nan) for r in members])),
        })
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    header = ("| group | seeds | success % (mean [95 % CI]) | IQM | path length m | average reward | "
              "reached 97.5 % | frames_to_target (median) | wall s (median) |")
    lines = [header, "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ci = r["success_ci"]
        path = "–" if r["path_length"] is None else (
            f"{r['path_length']:.1f} [{r['path_length_ci'][0]:.1f}, {r['path_length_ci'][1]:.1f}]")
        lines.append(
            f"| {r['group']} | {len(r['seeds'])} | {r['success_mean']:.1f} [{ci[0]:.1f}, {ci[1]:.1f}] | "
            f"{r['success_iqm']:.1f} | {path} | {r['average_reward']:.2f} [{r['reward_ci'][0]:.2f}, "
            f"{r['reward_ci'][1]:.2f}] | {r['reached_target']} | {_fmt(r['frames_to_target_median'], 0)} | "
            f"{_fmt(r['wall_time_s_median'])} |"
        )
    return "\n".join(lines)


def plot_curves(runs: list[Run], path: Path) -> None:
    """Evaluation success and average reward against frames: mean and 95 % bootstrap band per group."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from uav_rl.plotting import save_png

    groups: dict[str, list[Run]] = defaultdict(list)
    for run in runs:
        if run.evaluations:
            groups[run.group].append(run)
    fig = Figure(figsize=(11, 4))
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    for name, members in sorted(groups.items()):
        frames = sorted({e["frames"] for r in members for e in r.evaluations})
        for ax, key, scale in ((left, "success_rate", 100.0), (right, "average_reward", 1.0)):
            # Each run's curve is held constant after its last evaluation (step interpolation).
            table = np.array([[_value_at(r.evaluations, f, key) * scale for f in frames] for r in members])
            mean = np.nanmean(table, axis=0)
            bands = np.array([bootstrap_ci(table[:, i][~np.isnan(table[:, i])]) for i in range(len(frames))])
            (line,) = ax.plot(frames, mean, label=f"{name} (n={len(members)})")
            ax.fill_between(frames, bands[:, 0], bands[:, 1], color=line.get_color(), alpha=0.2)
    left.set_ylabel("evaluation success (%)")
    right.set_ylabel("average episode reward")
    for ax in (left, right):
        ax.set_xlabel("environment frames")
        ax.grid(alpha=0.3)
    if groups:
        left.legend(fontsize=7, loc="lower right")
    fig.suptitle("mean and 95 % bootstrap CI over seeds")
    fig.tight_layout()
    save_png(fig, path)


def _value_at(evaluations: list[dict[str, Any]], frames: int, key: str) -> float:
    before = [e for e in evaluations if e["frames"] <= frames]
    return float(before[-1][key]) if before else math.nan


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uav_rl.compare", description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path, help="run dirs or multirun dirs")
    parser.add_argument("--plot", type=Path, help="write the learning-curve figure here (PNG)")
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args(argv)
    try:
        runs = find_runs(args.dirs)
    except (FileNotFoundError, json.JSONDecodeError, yaml.YAMLError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    if not runs:
        print(f"error: no summary.json under {', '.join(map(str, args.dirs))}", file=sys.stderr)
        return 2
    rows = group_rows(runs)
    print(markdown_table(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    if args.plot:
        plot_curves(runs, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
