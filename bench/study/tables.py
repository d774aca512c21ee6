"""The reproduction stages' sections (``report: table``) and the Table-2 section that puts them beside the paper."""

from __future__ import annotations

import math
import shutil
import statistics

from bench.study.stages import Study
from uav_rl.compare import Improvement, Run, find_runs, group_rows, improvements, markdown_table, write_curves
from uav_rl.env import BUILTIN_MAPS
from uav_rl.planners import plan, visibility_lower_bound

MAPS = ("simple", "mixed", "dense")
# Table 2 of the paper (one unpublished map; 200 test episodes): average reward, path length m, success %.
PAPER_TABLE2 = {"fdppo": (29.59, 377.75, 97.5), "ppo": (18.36, 431.82, 91.9)}


def per_seed_table(runs: list[Run]) -> str:
    """One row per run from its summary.json (frames_to_target: first evaluation at >= 97.5 %)."""
    lines = ["| group | seed | final success % | frames_to_target | path length m | average reward | wall s |",
             "|---|---|---|---|---|---|---|"]
    for run in sorted(runs, key=lambda r: (r.group, r.summary.get("seed", 0))):
        s = run.summary
        path = "–" if s.get("path_length") is None else f"{s['path_length']:.1f}"
        lines.append(f"| {run.group} | {s.get('seed')} | {100 * s['success_rate']:.1f} | "
                     f"{s.get('frames_to_target') or '–'} | "
                     f"{path} | {s['average_reward']:.2f} | {s.get('wall_time_s', math.nan):.1f} |")
    return "\n".join(lines)


def trajectory_figures(study: Study, runs: list[Run]) -> str:
    """Copy each map's seed-0 evaluation paths (trajectories.png of the run) for both algorithms into docs."""
    images = []
    for run in sorted(runs, key=lambda r: (r.summary["env"], r.summary["algo"])):
        if run.summary.get("seed") == 0 and (run.path / "trajectories.png").is_file():
            name = f"trajectories_{run.summary['algo']}_{run.summary['env']}.png"
            shutil.copyfile(run.path / "trajectories.png", study.figures / name)
            images.append(f"![{run.summary['algo']} on {run.summary['env']}, seed 0: evaluation paths](figures/{name})")
    return ("Evaluation paths of seed 0 (the first 12 of the 200 start headings; failed paths grey, ending in a "
            "cross):\n\n" + "\n".join(images))


def report_stage(study: Study, stage: str) -> tuple[list[dict], list[Improvement]]:
    """Write the stage's section; return its group rows and its P(FD-PPO > PPO) per map (for Table 2)."""
    spec = study.stages[stage]
    runs = find_runs([study.sweep_dir(stage)])
    rows = group_rows(runs)
    figure = study.figures / f"study_{stage}.png"
    write_curves(runs, figure)
    command, revision = study.provenance(stage)
    body = (f"### {spec.title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision})\n\n"
            + markdown_table(rows) + f"\n\n![{stage}: evaluation success and reward against frames]"
            f"(figures/{figure.name})")
    if spec.trajectories:
        body += "\n\n" + trajectory_figures(study, runs)
    if spec.per_seed:
        body += "\n\nPer seed:\n\n" + per_seed_table(runs)
    study.write(f"study-{stage}", body)
    return rows, improvements(runs, "fdppo", "ppo")


def references(headings: int = 8) -> dict[str, tuple[float | None, int, float]]:
    """Per map: mean hybrid-A* path over evenly spaced start headings (None if none found), how many were
    found, and the visibility lower bound."""
    out = {}
    for name in MAPS:
        spec = BUILTIN_MAPS[name]
        lengths = [plan(spec, initial_heading=2 * math.pi * i / headings).path_length for i in range(headings)]
        found = [x for x in lengths if x is not None]
        out[name] = (statistics.mean(found) if found else None, len(found), visibility_lower_bound(spec).length)
    return out


def improvement_lines(study: Study, improvements_by_stage: dict[str, list[Improvement]]) -> list[str]:
    """The P(FD-PPO > PPO) per map table: the chance that an FD-PPO run's success beats a PPO run's."""
    lines = ["| map | sweep | FD-PPO group | PPO group | runs FD-PPO / PPO | P(FD-PPO > PPO) [95 % CI] |",
             "|---|---|---|---|---|---|"]
    for name in MAPS:
        for stage, items in improvements_by_stage.items():
            for item in (i for i in items if i.map == name):
                lines.append(f"| {name} | {study.stages[stage].table2} | {item.x_group} | "
                             f"{item.y_group} | {item.x_runs} / {item.y_runs} | {item.probability:.2f} "
                             f"[{item.ci[0]:.2f}, {item.ci[1]:.2f}] |")
    return lines


def table2(study: Study, rows_by_stage: dict[str, list[dict]],
           improvements_by_stage: dict[str, list[Improvement]]) -> None:
    """The paper's Table 2 beside ours per map (every stage with a ``table2`` label), with hybrid A*'s path,
    the visibility lower bound and P(FD-PPO > PPO) per map."""
    refs = references()
    lines = ["| map | method | seeds | average reward | path length m | success % |", "|---|---|---|---|---|---|"]
    lines += [f"| paper's map | paper: {algo.upper().replace('DPPO', 'D-PPO')} | 1 | {r:.2f} | {p:.2f} | {s:.1f} |"
              for algo, (r, p, s) in PAPER_TABLE2.items()]
    for name in MAPS:
        for stage, rows in rows_by_stage.items():
            for row in rows:
                if f" on {name}" not in row["group"]:
                    continue
                label = f"{study.stages[stage].table2}: {row['group'].split(' on ')[0]}"
                ci, pci, rci = row["success_ci"], row["path_length_ci"], row["reward_ci"]
                path = f"{row['path_length']:.1f} [{pci[0]:.1f}, {pci[1]:.1f}]" if row["path_length"] else "–"
                lines.append(f"| {name} | {label} | {len(row['seeds'])} | {row['average_reward']:.2f} "
                             f"[{rci[0]:.2f}, {rci[1]:.2f}] | {path} | {row['success_mean']:.1f} "
                             f"[{ci[0]:.1f}, {ci[1]:.1f}] |")
        planned, found, bound = refs[name]
        length = "–" if planned is None else f"{planned:.1f}"
        lines.append(f"| {name} | hybrid A* (mean over the {found} of 8 start headings it solved) | – | – | {length} "
                     "| – |")
        lines.append(f"| {name} | lower bound (visibility graph, no turn limit) | – | – | {bound:.1f} | – |")
    body = ("### Table 2 side by side (ours: mean [95 % stratified-bootstrap CI] over seeds, 200 evaluation "
            "episodes per run)\n\n" + "\n".join(lines))
    pairs = {stage: items for stage, items in improvements_by_stage.items() if items}
    if pairs:
        body += ("\n\nP(FD-PPO > PPO) per map: the probability that an FD-PPO run's success rate beats a PPO "
                 "run's (ties count 1/2; rliable, stratified-bootstrap 95 % CI over runs):\n\n"
                 + "\n".join(improvement_lines(study, pairs)))
    study.write("study-table2", body)
