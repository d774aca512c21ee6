"""``python -m uav_rl.benchmark [checkpoint=PATH | checkpoint=[A,B]] [suite=heldout] [episodes=100]``.

Flies every map of a suite (``uav_rl/benchmarks/<suite>/*.yaml``, or a directory of map files) with each
checkpoint, ``episodes`` deterministic episodes per map from random initial headings, and reports per map:
success / collision / out-of-bounds / timeout rates, the mean path of the successful episodes, path / lower
bound (the visibility-graph bound), path / hybrid A* from the same heading (``planner_episodes`` per map) and
SPL (success weighted by lower bound / max(path, bound), Anderson et al. 2018 as in Habitat). Writes
``benchmark.json`` and ``benchmark.png`` (one panel per map, the first checkpoint's paths); several
checkpoints give a side-by-side table, as RL Zoo's benchmark tables do.

benchmark.json is rewritten after every map, with ``"partial": true`` until the last one (the key is gone from the
finished file), and beside it ``benchmark.partial.pt`` keeps the settings and the figure's paths so far. The same
command in the same run dir (``hydra.run.dir=RUN``) continues a partial benchmark, flying only the maps it lacks, and
ends with the uninterrupted run's benchmark.json; other settings, maps or checkpoints are refused in one line.
SIGTERM or Ctrl-C finishes the map under way, prints one line with that command and exits 128 + the signal.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig
from tqdm import tqdm

from uav_rl import checkpoint as ckpt
from uav_rl.api import Planner
from uav_rl.cli import FAILED_FILE, command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, BenchmarkConfig, ConfigError, register_configs
from uav_rl.env.maps import MapSpec, load_map
from uav_rl.evaluation import CLEARANCE_KEYS, EpisodeResults
from uav_rl.flight import resolve_device
from uav_rl.interrupt import GracefulStop, Interrupted
from uav_rl.planners import visibility_lower_bound
from uav_rl.plotting import plot_suite
from uav_rl.references import planner_length, replanning_rival, spl

register_configs()

SUITES_DIR = Path(__file__).resolve().parent / "benchmarks"
SEED_OFFSET = 20_000  # headings apart from training (seed) and training's evaluation (seed + 10 000)
PARTIAL_FILE = "benchmark.partial.pt"
"""Beside a partial benchmark.json: the settings it is flown with and the figure's panels so far (removed at the end)."""
STOP_NOTICE = "this map and writing benchmark.json"
Panel = tuple[MapSpec, Any, Any, str]  # a map, the paths drawn on it, their success flags, the title


def suite_maps(suite: str) -> list[Path]:
    """The map files of a named suite or of a directory, sorted."""
    folder = SUITES_DIR / suite if (SUITES_DIR / suite).is_dir() else Path(suite).expanduser()
    maps = sorted(folder.glob("*.yaml")) if folder.is_dir() else []
    if not maps:
        named = sorted(p.name for p in SUITES_DIR.iterdir() if p.is_dir())
        raise ConfigError(f"suite={suite!r}: not a suite {named} nor a directory of map .yaml files")
    return maps


def checkpoints_of(value: Any) -> list[str | None]:
    """``checkpoint`` as a list: one path, several, or [None] for the shipped generalist."""
    if value is None:
        return [None]
    if isinstance(value, (list, tuple)) or (hasattr(value, "__iter__") and not isinstance(value, str)):
        paths = [None if v is None else str(v) for v in value]
        if not paths:
            raise ConfigError("checkpoint=[]: give a checkpoint, a run dir, a list of them, or null (the shipped one)")
        return paths
    return [str(value)]


def fly_map(record: ckpt.PolicyCheckpoint, spec: MapSpec, cfg: BenchmarkConfig,
            device: torch.device) -> tuple[dict[str, Any], EpisodeResults]:
    """One checkpoint on one map (its config flying that map): the per-map row of benchmark.json and the
    episodes."""
    results, env_config = Planner(record, cfg, device=device).episodes(spec, episodes=cfg.episodes,
                                                                       seed=cfg.seed + SEED_OFFSET)
    metrics = results.metrics()
    bound = visibility_lower_bound(spec, uav_radius=env_config.uav_radius).length
    ok = results.success.nonzero().flatten().tolist()
    ratios = []
    for i in ok[: cfg.planner_episodes]:
        reference = planner_length(spec, float(results.initial_heading[i]), env_config)
        if reference is not None:
            ratios.append(float(results.path_length[i]) / reference)
    rival = replanning_rival(spec, results, env_config, episodes=cfg.planner_episodes) if env_config.sensed else {}
    row = {
        "map": spec.name,
        **{k: metrics[k] for k in ("episodes", "success_rate", "collision_rate", "out_of_bounds_rate",
                                   "timeout_rate", "path_length", "moving_collision_rate", "min_separation",
                                   "decision_path_length", *CLEARANCE_KEYS)},
        "lower_bound": round(bound, 2) if math.isfinite(bound) else None,
        "path_ratio_lower_bound": float((results.path_length[ok] / bound).mean()) if ok and math.isfinite(bound)
        else None,
        "path_ratio_planner": sum(ratios) / len(ratios) if ratios else None,
        "planner_episodes": len(ratios),
        "spl": spl(results, bound),
        **({"shield_rate": metrics["shield_rate"]} if "shield_rate" in metrics else {}),
        # sensed maps: the share of the obstacles known at the end; the policy's time per decision (batched), against
        # the replanning rival's searches (a timing: a resumed benchmark's differs from the straight run's)
        **({"discovered": metrics["discovered"], "decision_time_ms": round(1e3 * (results.decision_time_s or 0.0), 3)}
           if "discovered" in metrics else {}),
        **rival,
    }
    return row, results


def map_spec(path: Path) -> MapSpec:
    spec = load_map(path)
    assert isinstance(spec, MapSpec)  # a file's map (a built-in name could be "random")
    return spec


def benchmark_map(record: ckpt.PolicyCheckpoint, map_path: Path, cfg: BenchmarkConfig,
                  device: torch.device) -> tuple[dict[str, Any], Panel]:
    """One checkpoint on one map file: its row of benchmark.json and the figure's panel."""
    spec = map_spec(map_path)
    row, results = fly_map(record.with_changes({"env.map": str(map_path), **cfg.env.changes()}), spec, cfg, device)
    shown = slice(0, cfg.paths_per_map)
    return row, (spec, results.trajectories[shown], results.success[shown].tolist(),
                 f"{spec.name}: {100 * row['success_rate']:.0f} %")


def checkpoint_entry(record: ckpt.PolicyCheckpoint, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """A checkpoint's entry of benchmark.json: its rows (the maps flown so far) and their means."""
    return {"checkpoint": str(record.source), "frames": record.frames, "maps": rows, "mean": _mean_row(rows)}


def _progress(record: ckpt.PolicyCheckpoint, maps: list[Path], done: int = 0) -> tqdm:
    source = record.source
    return tqdm(maps[done:], desc=source.name if source is not None else record.name, unit="map",
                initial=done, total=len(maps))


def benchmark_checkpoint(record: ckpt.PolicyCheckpoint, maps: list[Path], cfg: BenchmarkConfig, device: torch.device,
                         ) -> tuple[dict[str, Any], list[Panel]]:
    """One checkpoint on every map: its entry of benchmark.json and the figure's panels (paths per map)."""
    rows, panels = [], []
    for map_path in _progress(record, maps):
        row, panel = benchmark_map(record, map_path, cfg, device)
        rows.append(row)
        panels.append(panel)
    return checkpoint_entry(record, rows), panels


def benchmark_suites(source: Path, settings: dict[str, BenchmarkConfig]) -> dict[str, tuple[dict[str, Any], list]]:
    """One checkpoint on each suite of ``settings`` (suite name -> its settings), on the CPU with one thread.

    A top-level function of plain arguments, so a process pool can fly several checkpoints at once (a study's
    report); each suite maps to its benchmark.json entry and the figure's panels.
    """
    torch.set_num_threads(1)
    record = ckpt.load_policy(source)
    return {suite: benchmark_checkpoint(record, suite_maps(suite), cfg, torch.device("cpu"))
            for suite, cfg in settings.items()}


def benchmark(cfg: BenchmarkConfig, run_dir: Path, inputs: tuple[list[Path], list[ckpt.PolicyCheckpoint]], *,
              stop: GracefulStop | None = None) -> dict[str, Any]:
    """Every checkpoint on every map of the suite; writes benchmark.json (after every map: partial until the
    last) and benchmark.png. A partial benchmark.json in ``run_dir`` is continued; ``stop``: the signal flag read
    between maps.

    Raises:
        ConfigError: ``run_dir`` holds a partial benchmark of other settings, maps or checkpoints.
        Interrupted: ``stop`` received a signal; benchmark.json holds the maps flown.
    """
    maps, records = inputs
    torch.set_num_threads(cfg.num_threads)
    device = resolve_device(cfg.device)
    settings = run_settings(cfg, maps, records)
    continued = load_partial(run_dir, settings, maps)
    report, panels = continued or ({"suite": cfg.suite, "episodes": cfg.episodes, "seed": cfg.seed,
                                    "shield": cfg.shield, "refine": cfg.refine, "refine_slack": cfg.refine_slack,
                                    **({"disturbance": settings["disturbance"]} if settings["disturbance"] else {}),
                                    "checkpoints": [], "partial": True}, [])
    entries = report["checkpoints"]
    for index, record in enumerate(records):
        if index == len(entries):
            entries.append(checkpoint_entry(record, []))
        rows = entries[index]["maps"]
        for map_path in _progress(record, maps, len(rows)):
            if stop is not None and stop.received is not None:
                save_partial(run_dir, report, settings, panels)
                done = sum(len(entry["maps"]) for entry in entries)
                raise Interrupted(stop.received, app="uav_rl.benchmark",
                                  stopped=f"after {done} of {len(maps) * len(records)} map flights",
                                  kept=f"their rows in {run_dir / 'benchmark.json'} (partial)",
                                  resume=f"hydra.run.dir={run_dir}")
            row, panel = benchmark_map(record, map_path, cfg, device)
            rows.append(row)
            entries[index] = checkpoint_entry(record, rows)
            if index == 0:
                panels.append(panel)
                if len(panels) == len(maps):
                    plot_suite(panels, path=run_dir / "benchmark.png")
                    panels = []  # drawn: a resume need not keep them
            save_partial(run_dir, report, settings, panels)
    del report["partial"]
    ckpt.write_json(run_dir / "benchmark.json", report)
    (run_dir / PARTIAL_FILE).unlink(missing_ok=True)
    if continued is not None:
        (run_dir / FAILED_FILE).unlink(missing_ok=True)  # the interruption's record: the run has now finished
    print(markdown_report(report))
    print(f"-> {run_dir} (benchmark.json, benchmark.png)")
    return report


def run_settings(cfg: BenchmarkConfig, maps: list[Path], records: list[ckpt.PolicyCheckpoint]) -> dict[str, Any]:
    """What a partial benchmark must share with the command that continues it: the settings that shape a row or
    the figure, each map file's contents and each checkpoint's weights (SHA-256 prefixes)."""
    def weights(record: ckpt.PolicyCheckpoint) -> str:
        digest = hashlib.sha256()
        for key in sorted(record.actor):
            digest.update(key.encode())
            digest.update(record.actor[key].detach().cpu().contiguous().view(-1).view(torch.uint8).numpy().tobytes())
        return digest.hexdigest()[:16]

    return {**{key: getattr(cfg, key) for key in ("suite", "episodes", "seed", "shield", "refine", "refine_slack",
                                                  "planner_episodes", "paths_per_map")},
            # The env.disturbance knobs given (None: none, as a partial benchmark written before the knobs reads).
            "disturbance": cfg.env.disturbance.given() or None,
            # The body radius given (absent: none, as a partial benchmark written before the field reads).
            **({"uav_radius": cfg.env.uav_radius} if cfg.env.uav_radius is not None else {}),
            **({"shield_margin": cfg.shield_margin} if cfg.shield_margin else {}),
            **({"shield_drift": True} if cfg.shield_drift else {}),
            "maps": [[path.name, hashlib.sha256(path.read_bytes()).hexdigest()[:16]] for path in maps],
            "checkpoints": [[str(record.source), weights(record)] for record in records]}


def save_partial(run_dir: Path, report: dict[str, Any], settings: dict[str, Any], panels: list[Panel]) -> None:
    """The side file (settings, the first checkpoint's panels not yet drawn), then benchmark.json: a kill between
    them leaves a side file one map ahead of the rows, which a resume ignores."""
    drawn = [{"trajectories": [path.clone() for path in paths], "successes": list(flags), "title": title}
             for _, paths, flags, title in panels]  # copies: a view would save the whole episode batch
    ckpt.save_checkpoint(run_dir / PARTIAL_FILE, {"settings": settings, "panels": drawn})
    ckpt.write_json(run_dir / "benchmark.json", report)


def load_partial(run_dir: Path, settings: dict[str, Any], maps: list[Path],
                 ) -> tuple[dict[str, Any], list[Panel]] | None:
    """A partial benchmark in ``run_dir`` (its report and the panels not yet drawn) to continue, or None (none, or
    a finished one: flown again from the start).

    Raises:
        ConfigError: the partial benchmark was flown with other settings, maps or checkpoints, or its side file is
            missing or not one this version wrote.
    """
    path = run_dir / "benchmark.json"
    try:
        report = json.loads(path.read_text()) if path.is_file() else None
    except (OSError, ValueError):
        report = None
    if not isinstance(report, dict) or report.get("partial") is not True:
        return None
    start_over = f"start over: delete {path} or give another hydra.run.dir"
    try:
        side = ckpt.load_checkpoint(run_dir / PARTIAL_FILE)
        stored, drawn = side["settings"], side["panels"]
        done = [len(entry["maps"]) for entry in report["checkpoints"]]
    except (ckpt.CheckpointError, KeyError, TypeError) as error:
        raise ConfigError(f"{path}: a partial benchmark whose {PARTIAL_FILE} is missing or not this version's "
                          f"({type(error).__name__}); {start_over}") from None
    for key, value in settings.items():
        old = stored.get(key) if isinstance(stored, dict) else None
        if old != value:
            if key in ("maps", "checkpoints"):  # [name, digest] pairs: named by their names
                names = [pair[0] for pair in old] if isinstance(old, list) else old
                what = (f"suite={settings['suite']!r}: its map files" if key == "maps" else
                        f"checkpoint={[name for name, _ in value]}: the checkpoints (or their weights)")
                what, old = f"{what} differ", names
            else:
                what = f"{key}={value!r}: differs"
            raise ConfigError(f"{what} from the partial benchmark in {run_dir} ({key}={old!r}); continue it with "
                              f"its overrides, or {start_over}")
    panels = [(map_spec(maps[i]), panel["trajectories"], panel["successes"], panel["title"])
              for i, panel in enumerate(drawn[:done[0] if done else 0])]
    return report, panels


def _mean_row(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Means over maps (None where no map has a value), and how many maps reach 97.5 % success."""
    def mean(key: str) -> float | None:
        values = [row[key] for row in rows if row.get(key) is not None]
        return sum(values) / len(values) if values else None

    def least(key: str) -> float | None:
        values = [row[key] for row in rows if row.get(key) is not None]
        return min(values) if values else None

    keys = ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate", "path_length",
            "path_ratio_lower_bound", "path_ratio_planner", "spl", "moving_collision_rate")
    for key in ("shield_rate", "discovered", "decision_time_ms", "path_ratio_replanner", "replanner_success_rate",
                "replan_time_mean_s"):
        if any(key in row for row in rows):
            keys += (key,)
    # The clearances of maps flown with them (a row written before they were reported has none): the mean of the
    # maps' means, and the least of their minima.
    clearances = {key: (least if key.endswith("_min") else mean)(key) for key in (
        "decision_path_length", "static_clearance_mean", "static_clearance_min", "patrol_clearance_mean",
        "patrol_clearance_min") if any(key in row for row in rows)}
    return {**{key: mean(key) for key in keys}, **clearances,
            "maps_at_97_5": sum(row["success_rate"] >= 0.975 for row in rows), "maps": len(rows)}


def markdown_report(report: dict[str, Any]) -> str:
    """Per map, one column group per checkpoint: success %, path / lower bound, path / hybrid A*, SPL."""
    def fmt(value: Any, spec: str) -> str:
        return "–" if value is None else format(value, spec)

    runs = report["checkpoints"]
    # On a suite with moving obstacles, the share of episodes that hit one (of all episodes) too.
    moving = any(m.get("min_separation") is not None for r in runs for m in r["maps"])
    shielded = any("shield_rate" in m for r in runs for m in r["maps"])
    clear = any("static_clearance_min" in m for r in runs for m in r["maps"])
    sensed = any("discovered" in m for r in runs for m in r["maps"])
    rival = any(m.get("replanner_episodes") for r in runs for m in r["maps"])
    extra = ((" · clearance p5 / min m (static · patrols)" if clear else "") + (" · moving hit %" if moving else "")
             + (" · shielded % of decisions" if shielded else "") + (" · discovered %" if sensed else "")
             + (" · path/replanning A* · decision ms / replan ms" if rival else ""))

    def clearance(m: dict[str, Any]) -> str:  # static, then the patrols' where there are any (a mean row: min only)
        cells = [f"{fmt(m.get(f'{name}_p5'), '.1f') + ' / ' if 'maps' not in m else ''}"
                 f"{fmt(m.get(f'{name}_min'), '.1f')}" for name in ("static_clearance", "patrol_clearance")
                 if name == "static_clearance" or m.get(f"{name}_min") is not None]
        return f" · {' · '.join(cells)}" if clear else ""

    def hit(m: dict[str, Any]) -> str:
        return (clearance(m) + (f" · {100 * m.get('moving_collision_rate', 0.0):.1f}" if moving else "")
                + ((f" · {100 * m['shield_rate']:.2f}" if "shield_rate" in m else " · –") if shielded else "")
                + ((f" · {100 * m['discovered']:.1f}" if m.get("discovered") is not None else " · –") if sensed else "")
                + (f" · {fmt(m.get('path_ratio_replanner'), '.3f')} · {fmt(m.get('decision_time_ms'), '.1f')} / "
                   f"{fmt(1e3 * m['replan_time_mean_s'] if m.get('replan_time_mean_s') else None, '.0f')}"
                   if rival else ""))

    legend = [f"[{i + 1}] {r['checkpoint']} ({r['frames']} frames)" for i, r in enumerate(runs)]
    header = "| map | " + " | ".join(f"[{i + 1}] success % · path/bound · path/A* · SPL{extra}"
                                     for i in range(len(runs)))
    lines = [*legend, "", header + " |", "|---" * (1 + len(runs)) + "|"]
    for i, row in enumerate(runs[0]["maps"]):
        cells = []
        for run in runs:
            m = run["maps"][i]
            cells.append(f"{100 * m['success_rate']:.1f} · {fmt(m['path_ratio_lower_bound'], '.3f')} · "
                         f"{fmt(m['path_ratio_planner'], '.3f')} · {fmt(m['spl'], '.3f')}{hit(m)}")
        lines.append(f"| {row['map']} | " + " | ".join(cells) + " |")
    means = [r["mean"] for r in runs]
    lines.append("| **mean** | " + " | ".join(
        f"{100 * m['success_rate']:.1f} ({m['maps_at_97_5']}/{m['maps']} maps ≥ 97.5 %) · "
        f"{fmt(m['path_ratio_lower_bound'], '.3f')} · {fmt(m['path_ratio_planner'], '.3f')} · {fmt(m['spl'], '.3f')}"
        f"{hit(m)}" for m in means) + " |")
    return "\n".join(lines)


def check_benchmark(cfg: BenchmarkConfig) -> tuple[list[Path], list[ckpt.PolicyCheckpoint]]:
    """The files: every map of the suite and every checkpoint, each read once (the checkpoints returned)."""
    resolve_device(cfg.device)  # cuda on a machine without one: refused before anything runs
    maps = suite_maps(cfg.suite)
    for path in maps:
        load_map(path)
    records = [ckpt.load_policy(path) for path in checkpoints_of(cfg.checkpoint)]
    for record in records:  # a disturbance the checkpoint's env refuses (e.g. ray noise without rays): refused now
        record.with_changes(cfg.env.changes())
    return maps, records


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="benchmark")
def main(cfg: DictConfig) -> None:
    with GracefulStop(STOP_NOTICE) as stop:  # from the start: Ctrl-C anywhere in the app is one line
        code, _ = run_app(cfg, BenchmarkConfig, functools.partial(benchmark, stop=stop), check=check_benchmark)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
