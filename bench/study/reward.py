"""The reward-robustness section (``report: reward`` stages, reported together): one table per (reward scale,
goal bonus) cell, every learner with CIs, P(learner > PPO), the FD diagnostics, and the success curves."""

from __future__ import annotations

import math
import statistics
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from bench.study.stages import Study
from uav_rl.compare import Run, find_runs, group_probability_of_improvement, group_rows

# The learners of the reward stages, in the order of their rows and curves.
REWARD_LEARNERS = ("ppo", "ppo_returns", "ppo_symlog", "ppo_popart", "fdppo", "fdppo_uniform", "fdppo_normalized")
DEFAULT_BONUS = 10.0  # RewardConfig.goal_bonus
DIAGNOSTICS = ("fd/saturation", "fd/segment_0_full", "fd/segment_5_full", "train/advantage_std",
               "train/critic_target_std", "reward/abs_max", "train/explained_variance")


def reward_stages(study: Study) -> list[str]:
    """The study's ``report: reward`` stages, in the stages file's order."""
    return [name for name, stage in study.stages.items() if stage.report == "reward"]


def run_means(run: Run, keys: tuple[str, ...]) -> dict[str, float | None]:
    """The mean over a run's logged batches of each ``group/name`` key (its csv logger's scalars)."""
    out: dict[str, float | None] = {}
    for key in keys:
        values = [float(line.split(",")[1]) for csv in run.path.glob(f"logs/*/scalars/{key}.csv")
                  for line in csv.read_text().splitlines() if line.strip()]
        out[key] = statistics.mean(values) if values else None
    return out


def reward_cell(run: Run) -> tuple[float, float, str]:
    """(reward scale, goal bonus, learner preset) of a reward-stage run, from its overrides (defaults 1, 10,
    fdppo: the training config's)."""
    given = dict(o.split("=", 1) for o in run.overrides)
    return (float(given.get("env.reward.scale", 1)), float(given.get("env.reward.goal_bonus", 10)),
            given.get("algo", "fdppo"))


def _frames(value: float | None) -> str:
    return "–" if value is None else f"{value:,.0f}"


def report_reward(study: Study) -> None:
    """One table per (reward scale, goal bonus) cell: every learner with CIs, P(learner > PPO), the best FD-PPO."""
    stages = [stage for stage in reward_stages(study) if study.sweep_dir(stage).exists()]
    runs = [r for stage in stages for r in find_runs([study.sweep_dir(stage)])]
    if not runs:
        return
    cells: dict[tuple[float, float], dict[str, list[Run]]] = {}
    for run in runs:
        scale, bonus, learner = reward_cell(run)
        cells.setdefault((scale, bonus), {}).setdefault(learner, []).append(run)
    sections: list[str] = []
    curves: dict[tuple[str, str], list[tuple[float, dict]]] = {}
    for (scale, bonus), learners in sorted(cells.items()):
        cell_runs = [r for members in learners.values() for r in members]
        rows = {row["group"]: row for row in group_rows(cell_runs)}
        lines = ["| learner | seeds | success % [95 % CI] | reached 97.5 % | frames to 97.5 % (median) | "
                 "path m [95 % CI] | P(learner > ppo) [95 % CI] | FD saturated % | segment 0 / 5 full % | "
                 "advantage std | critic target std | explained variance |", "|---" * 12 + "|"]
        ranked = []
        for learner in REWARD_LEARNERS:
            members = learners.get(learner)
            if not members:
                continue
            row = rows[members[0].group]
            ci, pci = row["success_ci"], row["path_length_ci"]
            path = "–" if row["path_length"] is None else f"{row['path_length']:.1f} [{pci[0]:.1f}, {pci[1]:.1f}]"
            if learner != "ppo" and "ppo" in learners:
                pair = group_probability_of_improvement(cell_runs, members[0].group, learners["ppo"][0].group)
                improvement = f"{pair.probability:.2f} [{pair.ci[0]:.2f}, {pair.ci[1]:.2f}]"
            else:
                improvement = "–"
            d = {k: [v for v in (run_means(r, DIAGNOSTICS)[k] for r in members) if v is not None] for k in DIAGNOSTICS}

            def mean(key: str, scale_by: float = 1.0, digits: int = 2, d: dict = d) -> str:
                return f"{scale_by * statistics.mean(d[key]):.{digits}f}" if d[key] else "–"
            full = (f"{mean('fd/segment_0_full', 100, 1)} / {mean('fd/segment_5_full', 100, 1)}"
                    if d["fd/segment_0_full"] else "–")
            lines.append(f"| {learner} | {len(members)} | {row['success_mean']:.1f} [{ci[0]:.1f}, {ci[1]:.1f}] | "
                         f"{row['reached_target']} | {_frames(row['frames_to_target_median'])} | {path} | "
                         f"{improvement} | {mean('fd/saturation', 100, 1)} | {full} | {mean('train/advantage_std')} | "
                         f"{mean('train/critic_target_std')} | {mean('train/explained_variance')} |")
            ranked.append((learner, row))
            if bonus == DEFAULT_BONUS:  # the scale axis at the default bonus, the bonus axis at scale 1
                curves.setdefault(("reward scale", learner), []).append((scale, row))
            if scale == 1:
                curves.setdefault(("goal bonus (reward scale 1)", learner), []).append((bonus, row))
        fd_rows = [(name, row) for name, row in ranked if name.startswith("fdppo")]
        best = ""
        if fd_rows:
            name, row = max(fd_rows, key=lambda item: (item[1]["success_mean"], -(item[1]["path_length"] or math.inf)))
            best = f"Best FD-PPO here: **{name}** ({row['success_mean']:.1f} %)."
        sections.append(f"#### reward scale {scale:g}, goal bonus {bonus:g}\n\n" + "\n".join(lines) + "\n\n" + best)
    figure = study.figures / "study_reward_scale.png"  # both axes: scale at bonus 10, bonus at scale 1
    plot_reward_curves(curves, figure)
    commands = "; ".join(f"`{command}` (revision {revision})"
                         for command, revision in (study.provenance(stage) for stage in stages))
    body = ("### Reward scale and goal bonus: FD-PPO against the baselines that target the same problem\n\n"
            f"Sweeps: {commands}; {len(runs)} runs. Success: the final evaluation (200 episodes); CIs: 95 % "
            "stratified bootstrap over seeds (rliable); P(learner > ppo): rliable's probability of improvement of "
            "the final success over plain PPO in the same cell. Diagnostics are means over each run's logged "
            "batches: FD saturated % is the fraction of rewards beyond the decomposition's capacity "
            "(k^M - 1)/(k - 1) = 63, segment j full % the fraction that fill segment j, advantage std the raw GAE "
            "advantage's std before PPO standardises it per minibatch, critic target std the std of what the "
            "critic regresses (after the learner's transform).\n\n"
            f"![success against reward scale](figures/{figure.name})\n\n" + "\n\n".join(sections))
    study.write("study-reward-scale", body)


def plot_reward_curves(curves: dict[tuple[str, str], list[tuple[float, dict]]], path: Path) -> None:
    """Final success per learner (mean and 95 % CI) against reward scale and against goal bonus, a panel each."""
    axes = sorted({axis for axis, _ in curves}, reverse=True)  # "reward scale" first
    figure = Figure(figsize=(5.6 * len(axes), 3.8))
    FigureCanvasAgg(figure)
    for i, axis in enumerate(axes):
        ax = figure.add_subplot(1, len(axes), i + 1)
        for j, learner in enumerate(REWARD_LEARNERS):
            points = sorted(curves.get((axis, learner), []), key=lambda item: item[0])
            if not points:
                continue
            x = [p[0] for p in points]
            y = [p[1]["success_mean"] for p in points]
            low = [p[1]["success_ci"][0] for p in points]
            high = [p[1]["success_ci"][1] for p in points]
            style = "-" if learner.startswith("fdppo") else "--"
            ax.plot(x, y, style, marker="o", color=f"C{j}", label=learner)
            ax.fill_between(x, low, high, color=f"C{j}", alpha=0.12)
        ax.set_xscale("log")
        ax.set_xlabel(axis)
        ax.set_ylabel("final success %")
        ax.set_ylim(-2, 102)
        ax.set_title(f"success against {axis.split(' (')[0]} (mixed, 5 seeds)")
        ax.grid(alpha=0.3)
    figure.axes[-1].legend(fontsize=7, loc="lower left")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
