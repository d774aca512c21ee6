"""The sections of stages whose runs are flown after training: ``report: generalist``, ``paper_paths``, ``suites``.

Every run's ``checkpoints/best.pt`` is flown with ``uav_rl.benchmark``'s flights (headings from seed 0 + 20 000,
never the training or training-evaluation ones), cached per run in ``benchmark_<stage>.json`` so that a report
reruns in seconds.
"""

from __future__ import annotations

import json
import multiprocessing
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from PIL import Image

from bench.study.stages import Study
from uav_rl.benchmark import benchmark_suites, markdown_report
from uav_rl.checkpoint import resolve_checkpoint
from uav_rl.compare import Run, find_runs
from uav_rl.config import BenchmarkConfig
from uav_rl.plotting import plot_suite

GENERALIST_EPISODES, GENERALIST_PLANNER_EPISODES = 100, 2
PAPER_PATH_PLANNER_EPISODES = 8


def compact_png(path: Path, colors: int = 64) -> None:
    """Re-save a figure with an adaptive palette (a 24-panel grid: ~400 kB -> ~100 kB in docs/)."""
    with Image.open(path) as image:
        image.convert("RGB").quantize(colors=colors).save(path, optimize=True)


def variant_label(run: Run, keys: list[str]) -> str:
    """``inflation=10, shaping=geodesic``: a run's values of the swept ``keys`` (last part of each key)."""
    values = dict(o.split("=", 1) for o in run.overrides)
    return ", ".join(f"{key.split('.')[-1]}={values.get(key)}" for key in keys)


def per_map(study: Study, entry: dict[str, Any]) -> str:
    """``uav_rl.benchmark``'s per-map table of one flown checkpoint, the checkpoint named as the docs name it."""
    return markdown_report({"checkpoints": [{**entry, "checkpoint": study.shown(Path(entry["checkpoint"]))}]})


def fly_runs(study: Study, runs: list[Run], stage: str, settings: dict[str, BenchmarkConfig]) -> dict[Path, dict]:
    """Each run's best.pt on every suite of ``settings``, ``study.jobs`` runs at a time, cached per run in
    ``benchmark_<stage>.json``; the runs flown now (not read from their cache) also return their panels."""
    flown: dict[Path, dict] = {}
    pending = []
    for run in runs:
        cached = run.path / f"benchmark_{stage}.json"
        if cached.is_file():
            flown[run.path] = {"entries": json.loads(cached.read_text()), "panels": None}
        else:
            pending.append(run)
    # fork: the workers inherit the loaded modules (and torch's one thread) instead of importing them again.
    with ProcessPoolExecutor(max_workers=max(1, study.jobs), mp_context=multiprocessing.get_context("fork")) as pool:
        futures = {run.path: pool.submit(benchmark_suites, resolve_checkpoint(run.path), settings) for run in pending}
        for run in pending:
            result = futures[run.path].result()
            entries = {suite: entry for suite, (entry, _) in result.items()}
            (run.path / f"benchmark_{stage}.json").write_text(json.dumps(entries))
            flown[run.path] = {"entries": entries, "panels": {suite: panels for suite, (_, panels) in result.items()}}
            print(f"flown {run.path.name}", flush=True)
    return flown


def report_generalist(study: Study, stage: str) -> None:
    """Fly every run's best.pt of a generalist stage on the held-out and the paper suites; per variant (the
    overrides the stage sweeps, seeds aside) the means over seeds, and the best run per map."""
    spec = study.stages[stage]
    runs = sorted(find_runs([study.sweep_dir(stage)]), key=lambda r: (r.group, r.summary["seed"]))
    keys = spec.varied()
    shield = spec.shielded
    settings = {"heldout": BenchmarkConfig(episodes=GENERALIST_EPISODES, planner_episodes=GENERALIST_PLANNER_EPISODES,
                                           shield=shield),
                "paper": BenchmarkConfig(planner_episodes=0, shield=shield)}
    flown = fly_runs(study, runs, stage, settings)
    per_group: dict[str, list[tuple[dict, dict, Path]]] = {}
    seconds_by_group: dict[str, list[float]] = {}
    figures = []
    for run in runs:
        values = dict(o.split("=", 1) for o in run.overrides)
        label = variant_label(run, keys) or "env=random (defaults)"
        entries = flown[run.path]["entries"]
        per_group.setdefault(label, []).append((entries["heldout"], entries["paper"], resolve_checkpoint(run.path)))
        seconds_by_group.setdefault(label, []).append(run.summary["wall_time_s"])
        if run.summary["seed"] == 0:
            name = "_".join([stage, *(f"{key.split('.')[-1]}-{values.get(key)}" for key in keys)])
            name = name.replace("[", "").replace("]", "").replace(",", "x") + ".png"  # [64,64] -> 64x64
            panels = flown[run.path]["panels"]
            if panels is not None:
                plot_suite(panels["heldout"], path=study.figures / name)
                compact_png(study.figures / name)
            if (study.figures / name).is_file():
                figures.append((label, name))
    lines = ["| FD-PPO on random maps | seeds | held-out success % (mean over maps; min-max over seeds) | "
             "maps ≥ 97.5 % | path / lower bound | path / hybrid A* | SPL | paper maps success % | training s |",
             "|---|---|---|---|---|---|---|---|---|"]
    best = None
    for group, items in sorted(per_group.items()):
        def stat(key: str, which: str = "heldout", items: list = items) -> str:
            values = [(h if which == "heldout" else p)["mean"][key] for h, p, _ in items]
            values = [v for v in values if v is not None]
            if not values:
                return "–"
            scale = 100 if key == "success_rate" else 1
            digits = 1 if scale == 100 else 3
            return (f"{scale * statistics.mean(values):.{digits}f} ({scale * min(values):.{digits}f}-"
                    f"{scale * max(values):.{digits}f})")
        seconds = seconds_by_group[group]
        at_target = "/".join(str(h["mean"]["maps_at_97_5"]) for h, _, _ in items)
        lines.append(f"| {group} | {len(items)} | {stat('success_rate')} | {at_target} of "
                     f"{items[0][0]['mean']['maps']} | {stat('path_ratio_lower_bound')} | "
                     f"{stat('path_ratio_planner')} | {stat('spl')} | "
                     f"{stat('success_rate', 'paper')} | {statistics.mean(seconds):.0f} |")
        for heldout, paper, source in items:
            key = (heldout["mean"]["success_rate"], heldout["mean"]["spl"] or 0.0)
            if best is None or key > best[0]:
                best = (key, source, group, heldout, paper)
    command, revision = study.provenance(stage)
    body = (f"### {spec.title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision}); each run's `checkpoints/best.pt` flown with `python -m uav_rl.benchmark "
            f"checkpoint=RUN suite=heldout episodes={GENERALIST_EPISODES} "
            f"planner_episodes={GENERALIST_PLANNER_EPISODES}{' shield=true' if shield else ''}` and `suite=paper` "
            "(100 episodes per map, headings from seed 0 + 20 000, never the training or training-evaluation "
            "ones).\n\n" + "\n".join(lines))
    if best is not None:
        _, source, group, heldout, paper = best
        body += (f"\n\nBest single run: {group}, `{study.shown(source)}`: "
                 f"held-out {100 * heldout['mean']['success_rate']:.1f} % "
                 f"({heldout['mean']['maps_at_97_5']}/{heldout['mean']['maps']} maps ≥ 97.5 %), paper maps "
                 f"{100 * paper['mean']['success_rate']:.1f} %. Per map:\n\n"
                 + per_map(study, heldout) + "\n\n" + per_map(study, paper))
    if figures:
        body += "\n\n" + "\n".join(f"![{label}: seed-0 paths on the held-out suite](figures/{name})"
                                     for label, name in figures)
    study.write(f"study-{stage}", body)


def report_paper_paths(study: Study, stage: str) -> None:
    """Fly each per-map run's best.pt on its own map; per (map, variant) the means over seeds of success, path,
    path / lower bound and path / hybrid A* from the same headings (the issue's target: <= 1.05)."""
    spec = study.stages[stage]
    runs = sorted(find_runs([study.sweep_dir(stage)]), key=lambda r: (r.group, r.summary["seed"]))
    keys = [key for key in spec.varied() if key != "env"]
    shield = spec.shielded
    settings = {"paper": BenchmarkConfig(planner_episodes=PAPER_PATH_PLANNER_EPISODES, shield=shield)}
    flown = fly_runs(study, runs, stage, settings)
    cells: dict[tuple[str, str], list[dict]] = {}
    for run in runs:
        label = variant_label(run, keys)
        own = next(row for row in flown[run.path]["entries"]["paper"]["maps"] if row["map"] == run.summary["env"])
        cells.setdefault((run.summary["env"], label), []).append(own)
    lines = ["| map | variant | seeds | success % | path m | path / lower bound | path / hybrid A* (min-max over "
             "seeds) |", "|---|---|---|---|---|---|---|"]
    for (name, label), rows in sorted(cells.items()):
        def mean(key: str, rows: list = rows) -> float | None:
            values = [row[key] for row in rows if row.get(key) is not None]
            return statistics.mean(values) if values else None
        ratios = [row["path_ratio_planner"] for row in rows if row.get("path_ratio_planner") is not None]
        spread = f" ({min(ratios):.3f}-{max(ratios):.3f})" if ratios else ""
        path, bound, planner = mean("path_length"), mean("path_ratio_lower_bound"), mean("path_ratio_planner")
        lines.append(f"| {name} | {label} | {len(rows)} | {100 * mean('success_rate'):.1f} | "
                     f"{'–' if path is None else f'{path:.1f}'} | {'–' if bound is None else f'{bound:.3f}'} | "
                     f"{'–' if planner is None else f'{planner:.3f}'}{spread} |")
    command, revision = study.provenance(stage)
    body = (f"### {spec.title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision}); each run's `checkpoints/best.pt` flown on its own map with `python -m uav_rl.benchmark "
            f"checkpoint=RUN suite=paper episodes=100 planner_episodes={PAPER_PATH_PLANNER_EPISODES}"
            f"{' shield=true' if shield else ''}` (headings from "
            "seed 0 + 20 000; path / hybrid A* over the first successful episodes, each against the search from its "
            "heading).\n\n" + "\n".join(lines))
    study.write(f"study-{stage}", body)


def _suite_cell(mean: dict[str, Any]) -> str:
    ratio = "–" if mean.get("path_ratio_planner") is None else f"{mean['path_ratio_planner']:.3f}"
    spl_value = "–" if mean.get("spl") is None else f"{mean['spl']:.3f}"
    return (f"{100 * mean['success_rate']:.1f} · {mean['maps_at_97_5']}/{mean['maps']} · {ratio} · {spl_value} · "
            f"{100 * (mean.get('moving_collision_rate') or 0.0):.1f}")


def report_suites(study: Study, stage: str) -> None:
    """Fly every run's best.pt of ``stage`` on each of its suites; per suite the mean over maps, per run."""
    spec = study.stages[stage]
    suites = spec.suites
    runs = sorted(find_runs([study.sweep_dir(stage)]), key=lambda r: r.summary["seed"])
    settings = BenchmarkConfig(episodes=GENERALIST_EPISODES, planner_episodes=GENERALIST_PLANNER_EPISODES)
    flights = fly_runs(study, runs, stage, dict.fromkeys(suites, settings))
    header = "| run | " + " | ".join(f"{suite}: success % · maps ≥ 97.5 % · path/A* · SPL · moving hit %"
                                      for suite in suites) + " | training s |"
    lines = [header, "|---" * (len(suites) + 2) + "|"]
    entries = []
    for run in runs:
        flown, panels = flights[run.path]["entries"], flights[run.path]["panels"]
        if panels is not None and run.summary["seed"] == 0:
            for suite in suites:
                figure = study.figures / f"{stage}_{suite}.png"
                plot_suite(panels[suite], path=figure)
                compact_png(figure)
        entries.append((run, flown))
        lines.append(f"| seed {run.summary['seed']} | " + " | ".join(_suite_cell(flown[suite]["mean"])
                                                                    for suite in suites)
                     + f" | {run.summary['wall_time_s']:.0f} |")
    command, revision = study.provenance(stage)
    body = (f"### {spec.title}\n\nSweep: `{command}` ({len(runs)} runs, `multirun/study/{stage}`, made at revision "
            f"{revision}); each run's `checkpoints/best.pt` flown with `python -m uav_rl.benchmark checkpoint=RUN "
            f"suite=SUITE episodes={GENERALIST_EPISODES} planner_episodes={GENERALIST_PLANNER_EPISODES}` (headings "
            "from seed 0 + 20 000; on the moving suite hybrid A* is the space-time oracle).\n\n" + "\n".join(lines))
    if entries:
        best_run, best = max(entries, key=lambda item: item[1][suites[0]]["mean"]["success_rate"])
        body += (f"\n\nPer map, seed {best_run.summary['seed']} (best on {suites[0]}):\n\n"
                 + "\n\n".join(per_map(study, best[suite]) for suite in suites))
        figures = sorted(study.figures.glob(f"{stage}_*.png"))
        body += "\n\n" + "\n".join(f"![{f.stem}: seed-0 paths](figures/{f.name})" for f in figures)
    study.write(f"study-{stage}", body)
