"""Training metrics from a collected batch, the torchrl logger behind ``logger.*``, and the run's figures."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from tensordict import TensorDictBase
from torchrl.record.loggers import Logger
from torchrl.record.loggers.csv import CSVLogger

import torchrl_fd as fd
from uav_rl.env.uav_env import REWARD_TERM_KEYS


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
    reward = nxt["reward"]
    metrics["reward/total"] = float(reward.mean())
    if cfg.algo.name == "fdppo":
        algo = cfg.algo
        components = fd.frequency_decompose(reward, k=algo.k, num_segments=algo.num_segments)
        for j, value in enumerate(components.reshape(-1, algo.num_segments).mean(0).tolist()):
            metrics[f"fd/segment_{j}"] = value
        metrics["fd/saturation"] = fd.saturation_fraction(reward, k=algo.k, num_segments=algo.num_segments)
    return metrics


class RunLogger:
    """One torchrl logger (wandb offline by default, csv, tensorboard) or none, plus the run's figures."""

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

    def _write(self, metrics: dict[str, Any], frames: int) -> None:
        assert self.logger is not None
        for key, value in metrics.items():
            if value is not None:
                self.logger.log_scalar(key, float(value), step=frames)

    def state_dict(self) -> dict[str, Any]:
        return {"next_log": self.next_log}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.next_log = state.get("next_log", 0)

    def finish(self, history: list[dict[str, Any]], episodes: Any, eval_env: Any) -> None:
        """Draw learning_curve.png and trajectories.png into the run dir, then close the logger."""
        from uav_rl.evaluate import plot_episodes
        from uav_rl.plotting import plot_learning_curve

        plot_learning_curve(history, path=self.run_dir / "learning_curve.png",
                            title=f"{self.cfg.algo.name} on {self.cfg.env.map}, seed {self.cfg.seed}")
        if episodes is not None:
            plot_episodes(eval_env, episodes, count=self.cfg.eval.trajectories,
                          path=self.run_dir / "trajectories.png", title=f"{self.cfg.algo.name}: evaluation paths")
        if self.logger is not None and hasattr(self.logger, "experiment"):
            finish = getattr(self.logger.experiment, "finish", None)
            if callable(finish):
                try:
                    finish()
                except Exception as error:  # summary and checkpoints are already on disk
                    print(f"warning: {self.cfg.logger.backend} failed to finish ({type(error).__name__}: {error})",
                          file=sys.stderr, flush=True)


def _plain_config(cfg: Any) -> dict[str, Any]:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(OmegaConf.structured(cfg))  # type: ignore[return-value]


