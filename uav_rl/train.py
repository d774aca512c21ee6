"""``python -m uav_rl.train``: PPO / FD-PPO on the UAV world, one visible loop.

collect -> advantage on the whole [N, T] batch -> minibatch epochs of ClipPPOLoss -> (evaluate) -> log,
with deterministic evaluation every ``eval.interval_frames`` and atomic checkpoints. The parts come from
:mod:`uav_rl.build`; FD-PPO differs from PPO only in the value estimator it builds.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tqdm import tqdm

from uav_rl import build
from uav_rl import checkpoint as ckpt
from uav_rl.cli import EXIT_FAILED, exit_on_failure, first_difference, first_line, record_failure, run_app
from uav_rl.collectors import WorkerDied
from uav_rl.config import (
    BOOKKEEPING_FIELDS,
    CONF_DIR,
    ConfigError,
    TrainConfig,
    register_configs,
    upgrade_stored_config,
    validate,
)
from uav_rl.env.maps import load_map
from uav_rl.evaluation import better, run_episodes
from uav_rl.interrupt import GracefulStop
from uav_rl.models import policy_scale
from uav_rl.planners.shield import Shield
from uav_rl.plotting import plot_episodes, plot_learning_curve
from uav_rl.run_logging import PhaseTimer, RunLogger, batch_metrics, explained_variance, tensorboard_missing

register_configs()

# Phases of the loop timed into summary.json's phase_time_s (wall seconds; the final save is not included).
# ``compile`` is algo.compile's compilation of the loss, before the first update.
PHASES = ("collect", "advantage", "compile", "update", "eval", "log", "checkpoint")
# ClipPPOLoss outputs averaged over a batch's minibatches into the train/* metrics.
LOSS_KEYS = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx", "clip_fraction")


class CollectorFailed(RuntimeError):
    """A collector worker died; the message names it and the last checkpoint (untouched)."""


class CompileFailed(RuntimeError):
    """algo.compile: torch.compile could not build the loss (the message says how to train without it)."""


class Interrupted(Exception):
    """Training stopped by a signal after writing its checkpoint."""

    def __init__(self, signum: int, checkpoint: Path, frames: int) -> None:
        super().__init__(
            f"stopped by signal {signum} at {frames} frames; checkpoint written to {checkpoint}. Resume with:\n"
            f"  python -m uav_rl.train <the same overrides> checkpoint.resume={checkpoint}"
        )
        self.signum = signum


class Trainer:
    """Holds the parts of one run; :meth:`run` is the loop."""

    def __init__(self, cfg: TrainConfig, run_dir: Path) -> None:
        self.cfg, self.run_dir = cfg, run_dir
        torch.set_num_threads(cfg.num_threads)
        torch.manual_seed(cfg.seed)
        self.device = device = build.resolve_device(cfg.device)
        algo = cfg.algo
        self.env = build.make_training_env(cfg, device)
        self.eval_env = build.make_env(cfg, num_envs=cfg.eval.episodes, seed=cfg.seed + cfg.eval.seed_offset,
                                       device=device)
        self.actor = build.build_actor(self.env, algo).to(device)
        # What evaluations fly (and so what best.pt is chosen by): the actor, inside the shield if it trains in one.
        self.eval_policy = Shield(self.actor, self.eval_env.config) if cfg.shield else self.actor
        self.critic = build.build_critic(self.env, algo).to(device)
        self.value_transform = build.build_value_transform(algo, self.critic, cfg.env.max_steps)
        if self.value_transform is not None:
            self.value_transform.to(device)
        self.advantage = build.build_value_estimator(algo, self.critic, self.value_transform)
        self.loss = build.build_loss(algo, self.actor, self.critic, self.advantage)
        # What the update calls: the loss itself, or (algo.compile) the same module under torch.compile, compiled
        # by compile_loss before the first update.
        self.loss_step = build.compiled(self.loss) if algo.compile else self.loss
        self.compiled = not algo.compile
        self.optimizer = build.build_optimizer(algo, self.actor, self.critic)
        self.update_keys = build.loss_input_keys(self.loss)
        self.collector = build.build_collector(cfg, self.env, self.actor, device)
        self.frames = 0
        self.next_eval = cfg.eval.interval_frames
        self.next_checkpoint = cfg.checkpoint.interval_frames
        self.history: list[dict[str, Any]] = []
        self.frames_to_target: int | None = None
        self.best: dict[str, Any] | None = None  # the evaluation best.pt holds (success, then shorter path)
        self.best_policy: dict[str, Any] | None = None  # best.pt's contents
        self.timer = PhaseTimer(PHASES)
        self.wall_time = 0.0  # seconds trained, over every resumed segment of the run
        self._clock_start = time.perf_counter()
        self.final_episodes = None
        self.logger = RunLogger(cfg, run_dir)
        if cfg.checkpoint.resume:
            self.restore(ckpt.load_checkpoint(ckpt.resolve_checkpoint(cfg.checkpoint.resume, prefer=("last.pt",))))

    # ------------------------------------------------------------------ loop

    def run(self) -> dict[str, Any]:
        cfg = self.cfg
        bar = tqdm(total=cfg.total_frames, initial=self.frames, unit="f", disable=not cfg.progress,
                   dynamic_ncols=True, desc=f"{cfg.algo.name} {cfg.env.map}")
        self._clock_start = time.perf_counter() - self.wall_time
        with GracefulStop() as stop:
            while self.frames < cfg.total_frames:
                with self.timer.phase("collect"):
                    batch = self.next_batch(bar)
                self.frames += batch.numel()
                with self.timer.phase("advantage"), torch.no_grad():
                    self.advantage(batch)
                    explained = explained_variance(batch)
                    self.encode_targets(batch)
                if not self.compiled:
                    with self.timer.phase("compile"):
                        try:
                            self.compile_loss(batch)
                        except CompileFailed:
                            bar.close()
                            self.collector.shutdown()  # multi_sync / ray workers do not outlive the error
                            raise
                with self.timer.phase("update"):
                    losses = self.update(batch)
                    losses["train/explained_variance"] = float(explained)
                    self.collector.update_policy_weights_(self.actor)
                self.schedule()
                evaluation = {}
                if self.frames >= self.next_eval or self.frames >= cfg.total_frames:
                    with self.timer.phase("eval"):
                        evaluation = self.evaluate()
                    self.next_eval = _next_multiple(self.next_eval, self.frames, cfg.eval.interval_frames)
                with self.timer.phase("log"):
                    self.log(batch, losses, evaluation, bar)
                self.wall_time = self.elapsed()
                if stop.received is not None:
                    self._finish(bar, complete=False)
                    raise Interrupted(stop.received, self.run_dir / "checkpoints" / "last.pt", self.frames)
                if cfg.total_frames > self.frames >= self.next_checkpoint:  # the last one is _finish's
                    with self.timer.phase("checkpoint"):
                        self.save()
                    self.next_checkpoint = _next_multiple(self.next_checkpoint, self.frames,
                                                          cfg.checkpoint.interval_frames)
        return self._finish(bar, complete=True)

    def next_batch(self, bar: tqdm) -> TensorDictBase:
        try:
            return self.collector.next_batch()
        except WorkerDied as error:
            bar.close()
            last = self.run_dir / "checkpoints" / "last.pt"
            where = (f"the last checkpoint {last} is intact: resume with checkpoint.resume={last}" if last.is_file()
                     else "no checkpoint was written yet")
            raise CollectorFailed(f"{error} at frame {self.frames}; {where}") from error

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """``algo.epochs`` passes of minibatch ClipPPOLoss steps over the batch; mean losses as floats.

        Each epoch visits every frame once in a fresh random order. Minibatches are indexed from the flat batch
        restricted to what the loss reads (5-6 entries of ~50), and the step's scalars are kept as tensors: the
        whole update syncs with the host once, at the end.
        """
        algo = self.cfg.algo
        data = batch.select(*self.update_keys).reshape(-1)
        parameters = list(self.actor.parameters()) + list(self.critic.parameters())
        keys: list[str] = []
        steps: list[torch.Tensor] = []
        for _ in range(algo.epochs):
            for index in torch.randperm(data.shape[0], device=data.device).split(algo.minibatch_size):
                out = self.loss_step(data[index])
                loss = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm, foreach=True)
                self.optimizer.step()
                keys = keys or [key for key in LOSS_KEYS if key in out.keys()]
                steps.append(torch.stack([*(out[key].detach().float().mean() for key in keys), grad_norm, loss.detach()]))
        means = torch.stack(steps).mean(dim=0).tolist()  # the one host sync of the update
        values = dict(zip([*keys, "grad_norm"], means[:-1], strict=True))
        if not math.isfinite(means[-1]):  # a non-finite loss in any step makes the mean non-finite
            # The weights of this batch are not saved: the last checkpoint on disk is the last good one.
            raise FloatingPointError(
                f"non-finite loss at frame {self.frames} ({values}); the last good checkpoint is "
                f"{self.run_dir / 'checkpoints' / 'last.pt'}"
            )
        return {f"train/{key}": value for key, value in values.items()}

    def compile_loss(self, batch: TensorDictBase) -> None:
        """algo.compile: compile the loss's forward and backward on one minibatch of ``batch``, then drop the
        gradients; no weight, optimiser state or random number changes, so the update that follows is the one an
        eager run would make, up to float rounding. A platform where inductor cannot build is one clear error."""
        data = batch.select(*self.update_keys).reshape(-1)
        index = torch.arange(self.cfg.algo.minibatch_size, device=data.device)
        rng = torch.get_rng_state()
        cuda_rng = torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None
        try:
            out = self.loss_step(data[index])
            (out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)).backward()
        except Exception as error:  # inductor has no C++ compiler, an unsupported op, ...
            raise CompileFailed(f"algo.compile=true: the compiled loss failed on its first minibatch "
                                f"({type(error).__name__}: {first_line(error)[:200]}); train with algo.compile=false (an "
                                f"error that stays then is not the compiler's)") from error
        finally:
            torch.set_rng_state(rng)
            if cuda_rng is not None:
                torch.cuda.set_rng_state_all(cuda_rng)
            self.optimizer.zero_grad(set_to_none=True)
        self.compiled = True

    def encode_targets(self, batch: TensorDictBase) -> None:
        """With a value transform: fold the batch's returns into its statistics, then train on encoded targets."""
        if self.value_transform is not None:
            target = batch.get("value_target")
            self.value_transform.update(target)
            batch.set("value_target", self.value_transform.encode(target))

    def schedule(self) -> None:
        """Learning-rate annealing and the template's std decay, both functions of frames."""
        algo, progress = self.cfg.algo, min(self.frames / self.cfg.total_frames, 1.0)
        if algo.anneal_lr:
            for group, base in zip(self.optimizer.param_groups, (algo.lr_actor, algo.lr_critic), strict=True):
                group["lr"] = base * max(1.0 - progress, 0.0)
        if algo.policy == "gaussian":
            decays = self.frames // algo.action_std_decay_frames
            std = max(algo.action_std_init - algo.action_std_decay * decays, algo.action_std_min)
            policy_scale(self.actor).set_std(std)

    def evaluate(self) -> dict[str, Any]:
        # Re-seeded every time: each evaluation flies the same initial headings (and random layouts), so
        # evaluations are comparable over training and a resumed run evaluates as the uninterrupted one.
        self.eval_env.set_seed(self.cfg.seed + self.cfg.eval.seed_offset)
        results = run_episodes(self.eval_env, self.eval_policy)
        self.final_episodes = results
        metrics = results.metrics()
        self.history.append({"frames": self.frames, "wall_time_s": round(self.elapsed(), 2), **metrics})
        if self.frames_to_target is None and metrics["success_rate"] >= self.cfg.eval.target_success:
            self.frames_to_target = self.frames
        if better(metrics, self.best):
            self.best = {"frames": self.frames, **metrics}
            self.best_policy = self.policy_state()
            ckpt.save_checkpoint(self.run_dir / "checkpoints" / "best.pt", self.best_policy)
        return {f"eval/{k}": v for k, v in metrics.items() if v is not None}

    def log(self, batch: TensorDictBase, losses: dict[str, float], evaluation: dict[str, Any], bar: tqdm) -> None:
        timer, frames = self.timer.last, batch.numel()
        metrics = {**batch_metrics(batch, self.cfg, losses), **evaluation,
                   "collect_fps": frames / timer["collect"], "update_fps": frames / timer["update"],
                   "advantage_time_s": timer["advantage"]}
        level = self.curriculum_level()
        if level is not None:
            metrics["train/curriculum_level"] = level
        self.logger.log(metrics, self.frames)
        bar.update(frames)
        bar.set_postfix(success=f"{self.history[-1]['success_rate']:.2f}" if self.history else "-",
                        train_success=f"{metrics.get('train/success_rate', float('nan')):.2f}",
                        fps=f"{metrics['collect_fps']:.0f}")

    def curriculum_level(self) -> float | None:
        """``env.curriculum``'s level where the training env is in this process (collector=single); None when
        there is no curriculum or each worker keeps its own."""
        env = self.collector.env
        return env.curriculum_level if self.cfg.env.curriculum.enabled and env is not None else None

    def elapsed(self) -> float:
        return time.perf_counter() - self._clock_start

    def _finish(self, bar: tqdm, *, complete: bool) -> dict[str, Any]:
        """The end of a run, finished or interrupted: checkpoint, evaluations, and (finished) the summary."""
        bar.close()
        self.save()
        self.collector.shutdown()
        ckpt.write_json(self.run_dir / "evaluations.json", {"evaluations": self.history})
        summary = self.summary()
        if complete:
            ckpt.write_json(self.run_dir / "summary.json", summary)
            self.draw()
        self.logger.close()
        return summary

    def draw(self) -> None:
        """learning_curve.png and trajectories.png (the last evaluation's paths) into the run dir."""
        cfg = self.cfg
        plot_learning_curve(self.history, path=self.run_dir / "learning_curve.png", target=cfg.eval.target_success,
                            title=f"{cfg.algo.name} on {cfg.env.map}, seed {cfg.seed}")
        if self.final_episodes is not None:
            # On a random map every env flies its own layout: draw env 0's path on env 0's layout only.
            count = 1 if self.eval_env.is_random else cfg.eval.trajectories
            episodes = self.final_episodes
            plot_episodes(self.eval_env.layout(0), episodes.trajectories[:count], episodes.success[:count].tolist(),
                          path=self.run_dir / "trajectories.png", title=f"{cfg.algo.name}: evaluation paths")

    # ------------------------------------------------------------------ state

    def summary(self) -> dict[str, Any]:
        last = self.history[-1] if self.history else {}
        return {
            "algo": self.cfg.algo.name,
            "env": self.cfg.env.map,
            "seed": self.cfg.seed,
            "frames": self.frames,
            "wall_time_s": round(self.wall_time, 2),
            **{k: last.get(k) for k in ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate",
                                        "average_reward", "path_length", "episodes", "moving_collision_rate",
                                        "min_separation")},
            "frames_to_target": self.frames_to_target,
            **({"curriculum_level": level} if (level := self.curriculum_level()) is not None else {}),
            "phase_time_s": {k: round(v, 3) for k, v in self.timer.total.items()},
        }

    def save(self) -> None:
        state = {
            "config": OmegaConf.to_container(OmegaConf.structured(self.cfg)),
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "frames": self.frames,
            "next_eval": self.next_eval,
            "next_checkpoint": self.next_checkpoint,
            "history": self.history,
            "frames_to_target": self.frames_to_target,
            "best": self.best,
            "best_policy": self.best_policy,  # so a resumed run (a new run dir) has its best.pt too
            "wall_time_s": self.wall_time,
            "phase_time_s": self.timer.total,
            "torch_rng": torch.get_rng_state(),
            "cuda_rng": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None,
            **self.collector.state_dict(),
            "logger": self.logger.state_dict(),
            "value_transform": None if self.value_transform is None else self.value_transform.state_dict(),
        }
        ckpt.save_checkpoint(self.run_dir / "checkpoints" / "last.pt", state)

    def policy_state(self) -> dict[str, Any]:
        """What ``checkpoints/best.pt`` holds: config, actor, critic, frames and the evaluation (no optimiser)."""
        return {
            "config": OmegaConf.to_container(OmegaConf.structured(self.cfg)),
            "actor": {k: v.detach().cpu().clone() for k, v in self.actor.state_dict().items()},
            "critic": {k: v.detach().cpu().clone() for k, v in self.critic.state_dict().items()},
            "frames": self.frames,
            "evaluation": self.best,
        }

    def restore(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.frames, self.next_eval = state["frames"], state["next_eval"]
        self.next_checkpoint, self.history = state["next_checkpoint"], state["history"]
        self.frames_to_target, self.wall_time = state["frames_to_target"], state["wall_time_s"]
        self.best, self.best_policy = state.get("best"), state.get("best_policy")
        if self.best_policy is not None:
            ckpt.save_checkpoint(self.run_dir / "checkpoints" / "best.pt", self.best_policy)
        self.timer.total.update(state.get("phase_time_s", {}))
        torch.set_rng_state(state["torch_rng"])
        if state.get("cuda_rng") is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        self.collector.load_state_dict(state, device=self.device, frames=self.frames, seed=self.cfg.seed)
        if self.value_transform is not None and state.get("value_transform") is not None:
            self.value_transform.load_state_dict(state["value_transform"])
        self.logger.load_state_dict(state.get("logger", {}))
        self.schedule()


def _next_multiple(scheduled: int, frames: int, interval: int) -> int:
    """The first point of the schedule scheduled, scheduled + interval, ... beyond ``frames``."""
    while scheduled <= frames:
        scheduled += interval
    return scheduled


def train(cfg: TrainConfig, run_dir: Path) -> dict[str, Any]:
    """Train with ``cfg``, writing every output under ``run_dir``; returns the summary.

    Raises:
        Interrupted: SIGTERM / SIGINT arrived; the checkpoint was written at the end of that batch.
    """
    return Trainer(cfg, run_dir).run()


# Fields a resumed run may change; any other difference from the checkpoint's config is an error.
RESUMABLE_CHANGES = (*BOOKKEEPING_FIELDS, "total_frames")


def check_train(config: TrainConfig) -> None:
    """Everything that can be refused before training starts: ranges, the map, the logger, a resume."""
    validate(config)
    load_map(config.env.map)
    if config.logger.backend == "tensorboard" and (missing := tensorboard_missing()):
        raise ConfigError(missing)
    if config.checkpoint.resume:
        state = ckpt.load_checkpoint(ckpt.resolve_checkpoint(config.checkpoint.resume, prefer=("last.pt",)))
        if "optimizer" not in state:
            raise ConfigError(f"checkpoint.resume={config.checkpoint.resume!r}: holds a policy only (best.pt); "
                              "resume from the run's checkpoints/last.pt")
        # Over today's schema: a field newer than the checkpoint compares as its default (the behaviour then).
        stored = OmegaConf.to_container(OmegaConf.merge(OmegaConf.structured(TrainConfig),
                                                        upgrade_stored_config(state["config"])))
        current = OmegaConf.to_container(OmegaConf.structured(config))
        difference = first_difference(stored, current, RESUMABLE_CHANGES)
        if difference is not None:
            key, old, new = difference
            raise ConfigError(
                f"checkpoint.resume: {key}={new!r} differs from the checkpoint's {key}={old!r}; resume with the "
                "run's original overrides (only checkpoint.*, logger.*, total_frames, device, progress and "
                "num_threads may change)"
            )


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


def _train_and_report(config: TrainConfig, run_dir: Path) -> dict[str, Any]:
    summary = train(config, run_dir)
    print(finished_line(summary, run_dir), flush=True)
    return summary


def objective(summary: dict[str, Any]) -> float:
    """What a sweeper maximises (``hydra/sweeper=fdppo_search``): the final success rate, and among equal rates
    the run that reached 97.5 % in fewer frames (a tie-break worth at most 0.01)."""
    reached = summary["frames_to_target"]
    late = 1.0 if reached is None else reached / summary["frames"]
    return float(summary["success_rate"] or 0.0) - 0.01 * late


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float | None:
    summaries: list[dict[str, Any]] = []

    def train_and_keep(config: TrainConfig, run_dir: Path) -> dict[str, Any]:
        summaries.append(_train_and_report(config, run_dir))
        return summaries[-1]

    try:
        code = run_app(cfg, TrainConfig, train_and_keep, check=check_train)
    except Interrupted as stop:
        print(stop, file=sys.stderr)
        code = 128 + stop.signum  # the shell's convention for "ended by this signal"
        record_failure(Path(HydraConfig.get().runtime.output_dir), code, str(stop))
        sys.exit(code)  # a signal stops the whole sweep, not one job
    except (CollectorFailed, CompileFailed) as failure:
        print(f"error: {failure}", file=sys.stderr)
        code = EXIT_FAILED
        record_failure(Path(HydraConfig.get().runtime.output_dir), code, str(failure))
    exit_on_failure(code)
    return objective(summaries[-1]) if summaries else None


if __name__ == "__main__":
    main()
