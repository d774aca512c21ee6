"""Training metrics from a collected batch and the torchrl logger behind ``logger.*`` (no figures: the trainer
draws those)."""

from __future__ import annotations

import importlib.util
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from torchrl.record.loggers import Logger
from torchrl.record.loggers.csv import CSVLogger

import torchrl_fd as fd
from uav_rl.env.uav_env import REWARD_TERM_KEYS
from uav_rl.planners.shield import SHIELDED_KEY


def batch_metrics(batch: TensorDictBase, cfg: Any, losses: dict[str, float]) -> dict[str, float]:
    """Episode outcomes finished in this batch, reward terms, and (fdppo) per-segment reward means."""
    nxt = batch["next"]
    done = nxt["done"].squeeze(-1)
    metrics: dict[str, float] = dict(losses)
    episodes = int(done.sum())
    metrics["train/episodes"] = episodes
    if episodes:
        success = nxt["success"].squeeze(-1)[done]
        metrics["train/episode_reward"] = float(nxt["episode_reward"].squeeze(-1)[done].mean())
        metrics["train/success_rate"] = float(success.float().mean())
        metrics["train/collision_rate"] = float(nxt["collision"].squeeze(-1)[done].float().mean())
        metrics["train/out_of_bounds_rate"] = float(nxt["out_of_bounds"].squeeze(-1)[done].float().mean())
        metrics["train/timeout_rate"] = float(nxt["truncated"].squeeze(-1)[done].float().mean())
        if success.any():
            metrics["train/path_length"] = float(nxt["path_length"].squeeze(-1)[done][success].mean())
    for key in REWARD_TERM_KEYS:
        if ("reward_terms", key) in nxt.keys(include_nested=True):
            metrics[f"reward/{key}"] = float(nxt["reward_terms", key].mean())
    if SHIELDED_KEY in nxt.keys():  # trained inside the shield: the share of decisions it replaced
        metrics["train/shield_rate"] = float(nxt[SHIELDED_KEY].float().mean())
    reward = nxt["reward"]
    metrics["reward/total"] = float(reward.mean())
    metrics["reward/abs_max"] = float(reward.abs().max())
    if "advantage" in batch.keys():  # the scale PPO sees before its per-minibatch standardisation
        metrics["train/advantage_std"] = float(batch["advantage"].std())
        metrics["train/critic_target_std"] = float(batch["value_target"].std())  # what the critic regresses
    decomposition = cfg.algo.fd
    if decomposition is not None:
        k, segments = decomposition.k, decomposition.num_segments
        components = fd.frequency_decompose(reward, k=k, num_segments=segments)
        flat = components.reshape(-1, segments)
        full = (flat.abs() >= 1).float().mean(0).tolist()
        for j, value in enumerate(flat.mean(0).tolist()):
            metrics[f"fd/segment_{j}"] = value
            metrics[f"fd/segment_{j}_full"] = full[j]  # the fraction of rewards that fill segment j
        metrics["fd/saturation"] = fd.saturation_fraction(reward, k=k, num_segments=segments)
    return metrics


def step_metrics(batch: TensorDictBase, cfg: Any, losses: dict[str, float], evaluation: dict[str, Any],
                 phase_seconds: dict[str, float], curriculum_level: float | None) -> dict[str, Any]:
    """Everything a training step logs: :func:`batch_metrics`, the evaluation (if one ran), the collector's and
    the update's frames per second, and the curriculum's level (if any)."""
    frames = batch.numel()
    metrics = {**batch_metrics(batch, cfg, losses), **evaluation,
               "collect_fps": frames / phase_seconds["collect"], "update_fps": frames / phase_seconds["update"],
               "advantage_time_s": phase_seconds["advantage"]}
    if curriculum_level is not None:
        metrics["train/curriculum_level"] = curriculum_level
    return metrics


def explained_variance(batch: TensorDictBase) -> torch.Tensor:
    """1 - Var[target - value] / Var[target] of the critic's values before the update, in reward units, over the
    batch (as Stable-Baselines3 logs it; the mean over the heads of a per-segment critic). A scalar tensor."""
    target, value = batch.get("value_target"), batch.get("state_value")
    target, value = target.reshape(-1, target.shape[-1]), value.reshape(-1, value.shape[-1])
    residual = torch.var(target - value, correction=0, dim=0)
    total = torch.var(target, correction=0, dim=0)
    return (1.0 - residual / (total + torch.finfo(target.dtype).eps)).mean()


class RunLogger:
    """One torchrl logger (wandb offline by default, csv, tensorboard) or none, falling back to csv on failure."""

    def __init__(self, cfg: Any, run_dir: Path) -> None:
        self.cfg, self.run_dir = cfg, run_dir
        self.next_log = 0
        self.logger: Logger | None = self._make(cfg.logger.backend)

    def _name(self) -> str:
        return f"{self.cfg.algo.name}_{Path(str(self.cfg.env.map)).stem}_s{self.cfg.seed}"

    def _make(self, backend: str) -> Logger | None:
        name = self._name()
        if backend == "none":
            return None
        if backend == "csv":
            return CSVLogger(exp_name=name, log_dir=str(self.run_dir / "logs"))
        if backend == "tensorboard":
            # Imported here: torchrl imports the optional tensorboard package on import of this module.
            from torchrl.record.loggers.tensorboard import TensorboardLogger

            return TensorboardLogger(exp_name=name, log_dir=str(self.run_dir / "tensorboard"))
        try:
            from torchrl.record.loggers.wandb import WandbLogger

            return WandbLogger(
                exp_name=name,
                offline=self.cfg.logger.mode == "offline",
                save_dir=str(self.run_dir),
                project=self.cfg.logger.project,
                config=_plain_config(self.cfg),
            )
        except Exception as error:  # no network (online mode), an unwritable wandb dir, a broken install
            return self._fall_back(error, "could not start")

    def _fall_back(self, error: Exception, what: str) -> Logger:
        """Warn once and continue with a csv logger: a logging failure never costs the run."""
        detail = str(error).strip().splitlines()[0] if str(error).strip() else ""
        print(f"warning: {self.cfg.logger.backend} {what} ({type(error).__name__}: {detail}); logging to csv in "
              f"{self.run_dir / 'logs'} instead", file=sys.stderr, flush=True)
        return CSVLogger(exp_name=self._name(), log_dir=str(self.run_dir / "logs"))

    def log(self, metrics: dict[str, Any], frames: int) -> None:
        """Log every metric at step = frames, at most once per ``logger.interval_frames`` (eval always)."""
        if self.logger is None:
            return
        has_eval = any(k.startswith("eval/") for k in metrics)
        if frames < self.next_log and not has_eval:
            return
        self.next_log = frames + self.cfg.logger.interval_frames
        try:
            self._write(metrics, frames)
        except Exception as error:
            if isinstance(self.logger, CSVLogger):  # csv (chosen or fallen back to) is the last resort
                raise
            self.logger = self._fall_back(error, "failed while logging")
            self._write(metrics, frames)  # the batch that failed goes to csv too

    def log_evaluation(self, metrics: dict[str, Any], frames: int) -> None:
        """Log an evaluation's ``eval/*`` entries at step = ``frames``, its own frame count (one flown in the
        background arrives batches later), leaving the training metrics' schedule as it is."""
        if self.logger is None:
            return
        try:
            self._write(metrics, frames)
        except Exception as error:
            if isinstance(self.logger, CSVLogger):
                raise
            self.logger = self._fall_back(error, "failed while logging")
            self._write(metrics, frames)

    def _write(self, metrics: dict[str, Any], frames: int) -> None:
        assert self.logger is not None
        for key, value in metrics.items():
            if value is not None:
                self.logger.log_scalar(key, float(value), step=frames)

    def state_dict(self) -> dict[str, Any]:
        return {"next_log": self.next_log}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.next_log = state.get("next_log", 0)

    def close(self) -> None:
        """Close the logger (wandb's run finishes and writes its summary); a failure here is a warning."""
        if self.logger is not None and hasattr(self.logger, "experiment"):
            finish = getattr(self.logger.experiment, "finish", None)
            if callable(finish):
                try:
                    finish()
                except Exception as error:  # summary and checkpoints are already on disk
                    print(f"warning: {self.cfg.logger.backend} failed to finish ({type(error).__name__}: {error})",
                          file=sys.stderr, flush=True)


def tensorboard_missing() -> str | None:
    """Why ``logger=tensorboard`` cannot work here (one line naming the pip command), or None if it can."""
    if importlib.util.find_spec("tensorboard") is None:
        return ("logger=tensorboard: the tensorboard package is not installed; pip install 'uav-rl[tensorboard]' "
                "(or pip install tensorboard), or use logger=wandb or logger=csv")
    return None


def _plain_config(cfg: Any) -> dict[str, Any]:
    return OmegaConf.to_container(OmegaConf.structured(cfg))  # type: ignore[return-value]


class PhaseTimer:
    """Wall seconds per named phase: ``with timer.phase("update"): ...``; ``last`` holds the latest."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.total = dict.fromkeys(names, 0.0)
        self.last = dict.fromkeys(names, 0.0)

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.last[name] = time.perf_counter() - start
            self.total[name] += self.last[name]
