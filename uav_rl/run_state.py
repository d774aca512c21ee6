"""A training run's resumable state: ``checkpoints/last.pt`` written and read back, the resume check, and the
run's summary.

last.pt holds the policy's keys (so :func:`uav_rl.checkpoint.load_policy` reads it as a policy too) and what a
resume needs to continue exactly where the run stopped: the optimiser, the counters and schedules, the evaluation
history and best.pt's contents, torch's RNG, the collector's state (the env's generator and the episodes in flight)
and the logger's. See docs/ARCHITECTURE.md, "The checkpoint record".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from uav_rl import checkpoint as ckpt
from uav_rl.build import TrainingParts
from uav_rl.config import BOOKKEEPING_FIELDS, LAYOUT_FIELDS, ConfigError, TrainConfig
from uav_rl.evaluation import Evaluator
from uav_rl.run_logging import PhaseTimer, RunLogger

# Fields a resumed run may change; any other difference from the checkpoint's config is an error.
RESUMABLE_CHANGES = (*BOOKKEEPING_FIELDS, *LAYOUT_FIELDS, "total_frames")
SUMMARY_METRICS = ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate", "average_reward",
                   "path_length", "decision_path_length", "episodes", "moving_collision_rate", "min_separation")


@dataclass
class Progress:
    """Where a run stands: frames trained, the next evaluation and checkpoint, seconds trained (over every
    resumed segment)."""

    frames: int
    next_eval: int
    next_checkpoint: int
    wall_time_s: float = 0.0

    def eval_due(self, total_frames: int) -> bool:
        """An evaluation is due: its interval has passed, or the run has ended."""
        return self.frames >= self.next_eval or self.frames >= total_frames

    def checkpoint_due(self, total_frames: int) -> bool:
        """A checkpoint is due before the end (the last one is written when the run ends)."""
        return total_frames > self.frames >= self.next_checkpoint

    def schedule_eval(self, interval: int) -> None:
        self.next_eval = _next_multiple(self.next_eval, self.frames, interval)

    def schedule_checkpoint(self, interval: int) -> None:
        self.next_checkpoint = _next_multiple(self.next_checkpoint, self.frames, interval)


def _next_multiple(scheduled: int, frames: int, interval: int) -> int:
    """The first point of the schedule scheduled, scheduled + interval, ... beyond ``frames``."""
    while scheduled <= frames:
        scheduled += interval
    return scheduled


def load_resume(config: TrainConfig) -> dict[str, Any]:
    """``checkpoint.resume``'s last.pt, checked against ``config``: only bookkeeping and total_frames may differ.

    Raises:
        ConfigError: a policy-only checkpoint, or a config that differs from the checkpoint's.
        CheckpointError: the file cannot be read.
    """
    resume = config.checkpoint.resume
    state = ckpt.load_checkpoint(resume, prefer=("last.pt",))
    if "optimizer" not in state:
        raise ConfigError(f"checkpoint.resume={resume!r}: holds a policy only (best.pt); "
                          "resume from the run's checkpoints/last.pt")
    # Over today's schema: a field newer than the checkpoint compares as its default (the behaviour then).
    stored = ckpt.config_as_dict(ckpt.stored_train_config(state["config"], label=f"checkpoint.resume={resume!r}"))
    difference = first_difference(_resolved(stored), _resolved(ckpt.config_as_dict(config)), RESUMABLE_CHANGES)
    if difference is not None:
        key, old, new = difference
        raise ConfigError(
            f"checkpoint.resume: {key}={new!r} differs from the checkpoint's {key}={old!r}; resume with the "
            "run's original overrides (only checkpoint.*, logger.*, total_frames, device, progress, num_threads "
            "and eval.background may change)"
        )
    return state


def save_run(path: Path, *, cfg: TrainConfig, parts: TrainingParts, progress: Progress, evaluator: Evaluator,
             timer: PhaseTimer, logger: RunLogger, pending_evaluations: list[dict[str, Any]] | None = None) -> None:
    """Atomically write last.pt: everything :func:`restore_run` needs to go on exactly (``pending_evaluations``:
    with ``eval.background``, the snapshots whose evaluations were not back, flown again on resume)."""
    state = {
        "config": ckpt.config_as_dict(cfg),
        "actor": parts.actor.state_dict(),
        "critic": parts.critic.state_dict(),
        "optimizer": parts.optimizer.state_dict(),
        "frames": progress.frames,
        "next_eval": progress.next_eval,
        "next_checkpoint": progress.next_checkpoint,
        **evaluator.state_dict(),  # history, frames_to_target, best, best_policy (a resumed run's best.pt)
        "wall_time_s": progress.wall_time_s,
        "phase_time_s": timer.total,
        "torch_rng": torch.get_rng_state(),
        "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
        **parts.collector.state_dict(),
        "logger": logger.state_dict(),
        "value_transform": None if parts.value_transform is None else parts.value_transform.state_dict(),
        **({} if pending_evaluations is None else {"pending_evaluations": pending_evaluations}),
    }
    ckpt.save_checkpoint(path, state)


def restore_run(state: dict[str, Any], *, parts: TrainingParts, evaluator: Evaluator, timer: PhaseTimer,
                logger: RunLogger, device: torch.device, seed: int) -> Progress:
    """Load last.pt's ``state`` into the parts, the evaluator, the timer and the logger; the run's progress."""
    parts.actor.load_state_dict(state["actor"])
    parts.critic.load_state_dict(state["critic"])
    parts.optimizer.load_state_dict(state["optimizer"])
    progress = Progress(frames=state["frames"], next_eval=state["next_eval"], next_checkpoint=state["next_checkpoint"],
                        wall_time_s=state["wall_time_s"])
    evaluator.load_state_dict(state)
    timer.total.update(state.get("phase_time_s", {}))
    torch.set_rng_state(state["torch_rng"])
    if state.get("cuda_rng") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda_rng"])
    parts.collector.load_state_dict(state, device=device, frames=progress.frames, seed=seed)
    if parts.value_transform is not None and state.get("value_transform") is not None:
        parts.value_transform.load_state_dict(state["value_transform"])
    logger.load_state_dict(state.get("logger", {}))
    return progress


def write_outputs(run_dir: Path, cfg: TrainConfig, *, progress: Progress, evaluator: Evaluator, timer: PhaseTimer,
                  curriculum_level: float | None, complete: bool,
                  layout: dict[str, Any] | None = None) -> dict[str, Any]:
    """evaluations.json, and for a run that finished (not one stopped by a signal) summary.json; the summary."""
    ckpt.write_json(run_dir / "evaluations.json", {"evaluations": evaluator.history})
    result = summary(cfg, progress=progress, evaluator=evaluator, timer=timer, curriculum_level=curriculum_level,
                     layout=layout)
    if complete:
        ckpt.write_json(run_dir / "summary.json", result)
    return result


def summary(cfg: TrainConfig, *, progress: Progress, evaluator: Evaluator, timer: PhaseTimer,
            curriculum_level: float | None, layout: dict[str, Any] | None = None) -> dict[str, Any]:
    """summary.json: the run's last evaluation, frames to the target, the seconds per phase, and the ``layout``
    the run used (who stepped the env and where evaluations flew: ``collector=auto`` decides it per machine)."""
    last = evaluator.history[-1] if evaluator.history else {}
    return {
        "algo": cfg.algo.name,
        "env": cfg.env.map,
        "seed": cfg.seed,
        "frames": progress.frames,
        "wall_time_s": round(progress.wall_time_s, 2),
        **{k: last.get(k) for k in SUMMARY_METRICS},
        "frames_to_target": evaluator.frames_to_target,
        **({"curriculum_level": curriculum_level} if curriculum_level is not None else {}),
        "phase_time_s": {k: round(v, 3) for k, v in timer.total.items()},
        **({"layout": layout} if layout is not None else {}),
    }


def finished_line(summary: dict[str, Any], run_dir: Path) -> str:
    """The one line a finished run prints: its Table-2 numbers and where its files are."""
    def fmt(value: Any, spec: str) -> str:
        return "–" if value is None else format(value, spec)

    files = [*sorted(p.name for p in run_dir.iterdir() if p.suffix in (".json", ".png")),
             *(f"checkpoints/{n}" for n in ("last.pt", "best.pt") if (run_dir / "checkpoints" / n).is_file())]
    success = summary["success_rate"]
    return (f"{summary['algo']} on {summary['env']} (seed {summary['seed']}, {summary['frames']} frames, "
            f"{summary['wall_time_s']:.0f} s): success {fmt(None if success is None else 100 * success, '.1f')} %, "
            f"path {fmt(summary['path_length'], '.1f')} m, reward {fmt(summary['average_reward'], '.2f')}, "
            f"97.5 % at {fmt(summary['frames_to_target'], 'd')} frames -> {run_dir} ({', '.join(files)})")


def objective(summary: dict[str, Any]) -> float:
    """What a sweeper maximises (``hydra/sweeper=fdppo_search``): the final success rate, and among equal rates
    the run that reached 97.5 % in fewer frames (a tie-break worth at most 0.01)."""
    reached = summary["frames_to_target"]
    late = 1.0 if reached is None else reached / summary["frames"]
    return float(summary["success_rate"] or 0.0) - 0.01 * late


def _resolved(config: dict[str, Any]) -> dict[str, Any]:
    """A config as a resume compares it: ``collector.kind=auto`` as what it resolves to (``single``), so a run
    written before ``auto`` was the default resumes with its own overrides (uav_rl.collectors.resolve_layout)."""
    collector = config.get("collector")
    if isinstance(collector, dict) and collector.get("kind") == "auto":
        return {**config, "collector": {**collector, "kind": "single"}}
    return config


def first_difference(old: Any, new: Any, ignored: tuple[str, ...], prefix: str = "") -> tuple[str, Any, Any] | None:
    """The first dotted key whose value differs between two nested dicts (skipping the ``ignored`` dotted keys and
    what lies below them)."""
    for key in sorted(set(old) | set(new)):
        name = f"{prefix}{key}"
        if name in ignored:
            continue
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            found = first_difference(a, b, ignored, f"{name}.")
            if found is not None:
                return found
        elif a != b:
            return name, a, b
    return None
