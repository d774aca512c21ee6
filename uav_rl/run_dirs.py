"""Run dirs as ``python -m uav_rl.compare`` reads them: finished runs (summary, evaluations, overrides) and runs
that did not finish, each file checked for the shape ``uav_rl.train`` writes (another shape is one line).
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from uav_rl.cli import FAILED_FILE, override_key
from uav_rl.config import BOOKKEEPING_FIELDS, LAYOUT_FIELDS

IGNORED_OVERRIDES = ("seed", "hydra", *BOOKKEEPING_FIELDS, *LAYOUT_FIELDS)
"""Overrides that do not tell runs apart (seeds, bookkeeping, where the work ran): a group is every run but for these
(a name matches an override of that key or below it)."""

__all__ = [
    "IGNORED_OVERRIDES","Run", "RunDirError", "UnfinishedRun", "find_runs", "find_unfinished", "unfinished_table"]


class RunDirError(ValueError):
    """A file under the compared dirs that cannot be read, or whose contents do not have the shape uav-rl writes;
    the message names the file and what was expected."""


def _read(path: Path, kind: str) -> Any:
    """The contents of a JSON or YAML (``kind``) file, or :class:`RunDirError` naming it."""
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) and error.strerror else type(error).__name__
        raise RunDirError(f"{path}: cannot be read ({reason})") from None
    try:
        return json.loads(text) if kind == "JSON" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError, RecursionError) as error:
        detail = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise RunDirError(f"{path}: not valid {kind} ({detail})") from None


def _number(value: Any, *, finite: bool = True) -> bool:
    """A JSON number (not a bool), finite unless ``finite=False``."""
    return (isinstance(value, numbers.Real) and not isinstance(value, bool)
            and (not finite or math.isfinite(float(value))))


def _shape_error(path: Path, expected: str) -> RunDirError:
    return RunDirError(f"{path}: not a file uav_rl.train writes ({expected})")


def _summary(path: Path) -> dict[str, Any]:
    """A run's summary.json, checked for what the tables read."""
    summary = _read(path, "JSON")
    if not isinstance(summary, dict):
        raise _shape_error(path, "a JSON object expected")
    rate = summary.get("success_rate")
    if not (_number(rate) and 0 <= rate <= 1):
        raise _shape_error(path, f"success_rate={rate!r}: a number in [0, 1] expected")
    if not _number(summary.get("average_reward")):
        raise _shape_error(path, f"average_reward={summary.get('average_reward')!r}: a finite number expected")
    for key in ("path_length", "wall_time_s"):
        if summary.get(key) is not None and not _number(summary[key]):
            raise _shape_error(path, f"{key}={summary[key]!r}: a finite number or null expected")
    target = summary.get("frames_to_target")
    if target is not None and not (isinstance(target, int) and not isinstance(target, bool)):
        raise _shape_error(path, f"frames_to_target={target!r}: an integer or null expected")
    seed = summary.get("seed")
    if not (isinstance(seed, int) and not isinstance(seed, bool)):
        raise _shape_error(path, f"seed={seed!r}: an integer expected")
    return summary


def _evaluations(path: Path) -> list[dict[str, Any]]:
    """A run's evaluations.json: ``{"evaluations": [{"frames", "success_rate", "average_reward", ...}, ...]}``."""
    data = _read(path, "JSON")
    entries = data.get("evaluations") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        raise _shape_error(path, 'an object with an "evaluations" list expected')
    for entry in entries:
        if not (isinstance(entry, dict) and isinstance(entry.get("frames"), int)
                and all(_number(entry.get(key), finite=False) for key in ("success_rate", "average_reward"))):
            raise _shape_error(path, f"evaluation {entry!r}: frames, success_rate and average_reward expected")
    return entries


def _overrides(path: Path) -> list[str]:
    """A run's .hydra/overrides.yaml: a list of override strings Hydra's parser reads."""
    if not path.is_file():
        return []
    overrides = _read(path, "YAML") or []
    if not (isinstance(overrides, list) and all(isinstance(o, str) for o in overrides)):
        raise _shape_error(path, "a list of override strings expected")
    for override in overrides:
        try:
            override_key(override)
        except Exception as error:  # Hydra's parser: OverrideParseException, and others for odd strings
            detail = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise _shape_error(path, f"override {override!r} does not parse: {detail}") from None
    return overrides


@dataclass
class Run:
    """One run dir: its ``summary.json``, Hydra overrides and evaluation history."""

    path: Path
    summary: dict[str, Any]
    overrides: list[str]
    evaluations: list[dict[str, Any]] = field(default_factory=list)

    @property
    def group(self) -> str:
        """``ALGO on MAP``, plus the overrides other than :data:`IGNORED_OVERRIDES` that tell the runs apart."""
        kept = [o for o in self.overrides if not _ignored(override_key(o))]
        base = f"{self.summary.get('algo')} on {self.summary.get('env')}"
        # `algo=ppo` is already in the name; `algo=ppo_paper` (same algo.name, other preset) is not.
        named = {f"algo={self.summary.get('algo')}", f"env={self.summary.get('env')}"}
        extra = [o for o in kept if o not in named]
        return base + (f" ({', '.join(sorted(extra))})" if extra else "")


def _ignored(key: str) -> bool:
    parts = key.split(".")
    return key.startswith("hydra") or any(".".join(parts[:i]) in IGNORED_OVERRIDES for i in range(1, len(parts) + 1))


def find_runs(paths: list[Path]) -> list[Run]:
    """Every run dir under ``paths`` (a dir with summary.json), sorted by path."""
    runs = []
    for root in paths:
        if not root.exists():
            raise FileNotFoundError(f"{root}: no such directory")
        candidates = [root] if (root / "summary.json").is_file() else sorted(p.parent for p in root.rglob("summary.json"))
        for run_dir in candidates:
            overrides = _overrides(run_dir / ".hydra" / "overrides.yaml")
            evaluations_file = run_dir / "evaluations.json"
            if evaluations_file.is_file():
                evaluations = _evaluations(evaluations_file)
            else:
                evaluations = _evaluations_from_csv(run_dir)
            runs.append(Run(run_dir, _summary(run_dir / "summary.json"), overrides, evaluations))
    return runs


@dataclass
class UnfinishedRun:
    """A Hydra job dir without ``summary.json``: ``exit_code``/``error`` from its ``failed.json``, else None."""

    path: Path
    overrides: list[str]
    exit_code: int | None
    error: str | None


def find_unfinished(paths: list[Path]) -> list[UnfinishedRun]:
    """Every training job dir under ``paths`` (Hydra's ``.hydra/`` of ``uav_rl.train``) without summary.json."""
    found = []
    for root in paths:
        for overrides_file in sorted(root.rglob(".hydra/overrides.yaml")):
            run_dir = overrides_file.parent.parent
            hydra_file = overrides_file.with_name("hydra.yaml")
            if (run_dir / "summary.json").is_file() or not hydra_file.is_file():
                continue
            hydra = _read(hydra_file, "YAML") or {}
            job = hydra.get("hydra") if isinstance(hydra, dict) else None
            job = job.get("job") if isinstance(job, dict) else None
            if not isinstance(job, dict) or job.get("name") != "train":
                continue  # an evaluate / benchmark / plan run dir (or not Hydra's file)
            failed = run_dir / FAILED_FILE
            record = _read(failed, "JSON") if failed.is_file() else {}
            if not (isinstance(record, dict) and isinstance(record.get("exit_code"), (int, type(None)))
                    and isinstance(record.get("error"), (str, type(None)))):
                raise _shape_error(failed, 'an object with "exit_code" (an integer) and "error" (a string) expected')
            found.append(UnfinishedRun(run_dir, _overrides(overrides_file), record.get("exit_code"),
                                       record.get("error")))
    return found


def unfinished_table(unfinished: list[UnfinishedRun], root: Path | None = None) -> str:
    """Markdown: one row per unfinished job (path relative to ``root`` where it lies below it)."""
    failed = sum(u.error is not None for u in unfinished)
    lines = [f"Unfinished jobs: {failed} failed, {len(unfinished) - failed} without a result (still running, "
             "or killed)", "", "| run | overrides | exit code | error |", "|---|---|---|---|"]
    for run in unfinished:
        path = run.path.relative_to(root) if root is not None and run.path.is_relative_to(root) else run.path
        kept = [o for o in run.overrides if not override_key(o).startswith("hydra")]
        code = "–" if run.exit_code is None else str(run.exit_code)
        error = "no summary.json or failed.json" if run.error is None else run.error.replace("|", "\\|")
        lines.append(f"| {path} | {' '.join(kept)} | {code} | {error} |")
    return "\n".join(lines)


def _evaluations_from_csv(run_dir: Path) -> list[dict[str, Any]]:
    """Evaluation history from a csv logger's ``scalars/eval/*.csv`` (runs without evaluations.json)."""
    columns: dict[str, dict[int, float]] = {}
    for key in ("success_rate", "average_reward"):
        for csv in run_dir.glob(f"logs/*/scalars/eval/{key}.csv"):
            try:
                rows = (line.split(",") for line in csv.read_text().splitlines() if line.strip())
                columns[key] = {int(float(step)): float(value) for step, value in rows}
            except (OSError, UnicodeDecodeError, ValueError, OverflowError):
                raise _shape_error(csv, "lines of STEP,VALUE expected") from None
    if len(columns) < 2:
        return []
    frames = sorted(set(columns["success_rate"]) & set(columns["average_reward"]))
    return [{"frames": f, "success_rate": columns["success_rate"][f], "average_reward": columns["average_reward"][f]}
            for f in frames]
