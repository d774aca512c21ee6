"""``python -m uav_rl.train``: PPO / FD-PPO on the UAV world, one visible loop.

collect -> advantage on the whole [N, T] batch -> minibatch epochs of ClipPPOLoss -> (evaluate) -> log,
with deterministic evaluation every ``eval.interval_frames`` and atomic checkpoints. The parts come from
:func:`uav_rl.build.training_parts`; FD-PPO differs from PPO only in the value estimator it builds. Evaluations
and best.pt are :class:`uav_rl.evaluation.Evaluator`'s, last.pt and the summary :mod:`uav_rl.run_state`'s.

Where a core is to spare (:func:`uav_rl.collectors.resolve_layout`), evaluations fly in a process of their own
(``eval.background``: :mod:`uav_rl.evaluation_process`), so the loop below waits for them only at the end; asked
for, the env steps in another while the update runs (``collector=async``: each batch collected with the weights of
the update before, its lag and importance ratios logged, the update decoupled PPO: docs/guide/whole-machine.md).
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig
from tensordict import TensorDictBase
from tqdm import tqdm

from uav_rl import build, run_state
from uav_rl import checkpoint as ckpt
from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.collectors import LAG_KEY, CollectorFailed, WorkerDied, check_layout, resolve_layout
from uav_rl.config import CONF_DIR, ConfigError, TrainConfig, register_configs
from uav_rl.env.maps import load_map
from uav_rl.evaluation import Evaluator, evaluation_episodes
from uav_rl.evaluation_process import EvaluationProcess, Snapshot
from uav_rl.interrupt import GracefulStop, Interrupted
from uav_rl.models import policy_scale
from uav_rl.plotting import plot_training_run
from uav_rl.run_logging import PhaseTimer, RunLogger, explained_variance, step_metrics, tensorboard_missing

register_configs()

# Phases of the loop timed into summary.json's phase_time_s (wall seconds; the final save is not included).
# ``compile`` is algo.compile's compilation of the loss, before the first update.
PHASES = ("collect", "advantage", "compile", "update", "eval", "log", "checkpoint")
STALE_WEIGHT_CAP = 2.0
"""``collector=async``: the largest weight pi_prox / pi_collected a stale frame's advantage gets (decoupled PPO)."""
# ClipPPOLoss outputs averaged over a batch's minibatches into the train/* metrics.
LOSS_KEYS = ("loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx", "clip_fraction")


class Trainer:
    """One run: :attr:`parts` (``uav_rl.build.TrainingParts``), :meth:`run` the loop; :meth:`prepare`,
    :meth:`update`, :meth:`staleness`, :meth:`compile_loss`, :attr:`frames`, :attr:`timer`, :attr:`evaluator`,
    :attr:`layout` (where the env steps and evaluations fly) and :attr:`evaluations` (the evaluation process, with
    ``eval.background``) are public for benches and tests.

    ``resume``: last.pt's contents (:func:`uav_rl.run_state.load_resume`); None reads ``checkpoint.resume``.
    """

    def __init__(self, cfg: TrainConfig, run_dir: Path, *, resume: dict[str, Any] | None = None) -> None:
        self.cfg, self.run_dir = cfg, run_dir
        torch.set_num_threads(cfg.num_threads)
        torch.manual_seed(cfg.seed)
        self.device = build.resolve_device(cfg.device)
        self.layout = resolve_layout(cfg, self.device)
        # Forked first: before the env process, the logger's threads and any field marcher of this process.
        self.evaluations = (EvaluationProcess(cfg, last_checkpoint=run_dir / "checkpoints" / "last.pt")
                            if self.layout.background_evaluation else None)
        try:
            self.parts = parts = build.training_parts(cfg, self.device, collector=self.layout.collector)
        except BaseException:  # (a bad map, memory): the evaluation process forked above ends with the trainer
            if self.evaluations is not None:
                self.evaluations.close()
            raise
        self.compile_pending = cfg.algo.compile  # the compiled loss is built on the first batch
        self.progress = run_state.Progress(frames=0, next_eval=cfg.eval.interval_frames,
                                           next_checkpoint=cfg.checkpoint.interval_frames)
        self.timer = PhaseTimer(PHASES)
        self.evaluator = Evaluator(
            parts.eval_env, parts.eval_policy, seed=cfg.seed + cfg.eval.seed_offset,
            target_success=cfg.eval.target_success, best_path=run_dir / "checkpoints" / "best.pt",
            record=lambda evaluation: ckpt.policy_record(cfg, parts.actor, parts.critic, frames=self.frames,
                                                         evaluation=evaluation),  # best.pt: no optimiser
            episodes=cfg.eval.episodes)
        self.logger = RunLogger(cfg, run_dir)
        self.result_times: dict[int, float] = {}
        """Seconds trained when each evaluation's result was in, by its frames (this segment's evaluations): a
        background evaluation's arrives batches after its frame; the time-to-solve benches count these."""
        self._clock_start = time.perf_counter()
        if resume is None and cfg.checkpoint.resume:
            resume = run_state.load_resume(cfg)
        if resume is not None:
            self.progress = run_state.restore_run(resume, parts=parts, evaluator=self.evaluator, timer=self.timer,
                                                  logger=self.logger, device=self.device, seed=cfg.seed)
            self.schedule()
            for state in resume.get("pending_evaluations", []):  # taken before the checkpoint, not back by then
                self.evaluate_snapshot(Snapshot(**state))

    @property
    def frames(self) -> int:
        return self.progress.frames

    def run(self) -> dict[str, Any]:
        cfg, progress, timer = self.cfg, self.progress, self.timer
        self._clock_start = time.perf_counter() - progress.wall_time_s
        with tqdm(total=cfg.total_frames, initial=progress.frames, unit="f", disable=not cfg.progress,
                  dynamic_ncols=True, desc=f"{cfg.algo.name} {cfg.env.map}") as bar, self._cleanup_on_error():
            with GracefulStop() as stop:  # the loop only: a signal in the final save takes its default action
                while progress.frames < cfg.total_frames:
                    with timer.phase("collect"):
                        batch = self.next_batch()
                    progress.frames += batch.numel()
                    with timer.phase("advantage"):
                        explained = self.prepare(batch)
                        staleness = {**self.staleness(batch), **self.decouple(batch)}
                    if self.compile_pending:
                        with timer.phase("compile"):
                            self.compile_loss(batch)
                    with timer.phase("update"):
                        losses = {**self.update(batch), "train/explained_variance": explained, **staleness}
                        self.parts.collector.update_policy_weights_(self.parts.actor)
                    self.schedule()
                    evaluation = {}
                    if progress.eval_due(cfg.total_frames):
                        with timer.phase("eval"):
                            evaluation = self.evaluate()
                        progress.schedule_eval(cfg.eval.interval_frames)
                    with timer.phase("log"):
                        self.log(batch, losses, evaluation, bar)
                        self.log_evaluations(wait=False)
                    progress.wall_time_s = self.elapsed()
                    if stop.received is not None:
                        self._finish(bar, complete=False)
                        raise Interrupted(stop.received, self.run_dir / "checkpoints" / "last.pt", progress.frames)
                    if progress.checkpoint_due(cfg.total_frames):  # the last one is _finish's
                        with timer.phase("checkpoint"):
                            self.save()
                        progress.schedule_checkpoint(cfg.checkpoint.interval_frames)
            return self._finish(bar, complete=True)

    def evaluate(self) -> dict[str, Any]:
        """The evaluation at this frame count: flown here (its ``eval/*`` entries), or a snapshot of the weights sent
        to the evaluation process (nothing to log yet)."""
        if self.evaluations is None:
            metrics = self.evaluator(self.frames, self.elapsed())
            self.result_times[self.frames] = self.elapsed()
            return metrics
        self.evaluations.submit(Snapshot.of(self.parts.actor, self.parts.critic, frames=self.frames,
                                            wall_time_s=self.elapsed()))
        return {}

    def evaluate_snapshot(self, snapshot: Snapshot) -> None:
        """A resume's evaluation left pending in its checkpoint: sent to the evaluation process, or flown here with
        the snapshot's weights in the actor for the while."""
        if self.evaluations is not None:
            self.evaluations.submit(snapshot)
            return
        actor, live = self.parts.actor, {k: v.clone() for k, v in self.parts.actor.state_dict().items()}
        actor.load_state_dict(snapshot.actor)
        try:
            results = evaluation_episodes(self.parts.eval_env, self.parts.eval_policy, seed=self.evaluator.seed,
                                          episodes=self.evaluator.episodes)
        finally:
            actor.load_state_dict(live)
        self.evaluator.add(snapshot.frames, snapshot.wall_time_s, results, self._snapshot_record(snapshot))

    def log_evaluations(self, *, wait: bool) -> None:
        """Book and log the evaluation process's evaluations back by now (``wait``: all of them)."""
        if self.evaluations is None:
            return
        for snapshot, results in self.evaluations.finished(frames=self.frames, wait=wait):
            metrics = self.evaluator.add(snapshot.frames, snapshot.wall_time_s, results,
                                         self._snapshot_record(snapshot))
            self.result_times[snapshot.frames] = self.elapsed()
            self.logger.log_evaluation(metrics, snapshot.frames)

    def _snapshot_record(self, snapshot: Snapshot) -> Any:
        def record(evaluation: dict[str, Any]) -> ckpt.PolicyCheckpoint:  # best.pt: the weights at that frame
            return ckpt.policy_record(self.cfg, snapshot.actor, snapshot.critic, frames=snapshot.frames,
                                      evaluation=evaluation)
        return record

    @contextlib.contextmanager
    def _cleanup_on_error(self) -> Iterator[None]:
        """A run that fails (a dead process, a non-finite loss) leaves no process of its own behind."""
        try:
            yield
        except Interrupted:  # _finish has ended them
            raise
        except BaseException:
            if self.evaluations is not None:
                self.evaluations.close()
            self.parts.collector.shutdown()  # any kind: async's env process, multi_sync's and ray's workers
            raise

    def next_batch(self) -> TensorDictBase:
        try:
            return self.parts.collector.next_batch()
        except WorkerDied as error:
            raise CollectorFailed.of(error, self.frames, self.run_dir / "checkpoints" / "last.pt") from error

    @torch.no_grad()
    def prepare(self, batch: TensorDictBase) -> float:
        """Advantages on the whole [N, T] batch (never minibatches: GAE would read them as one trajectory), value
        targets encoded by the value transform (if any); the critic's explained variance."""
        self.parts.advantage(batch)
        explained = float(explained_variance(batch))
        transform = self.parts.value_transform
        if transform is not None:
            target = batch.get("value_target")
            transform.update(target)
            batch.set("value_target", transform.encode(target))
        return explained

    @torch.no_grad()
    def staleness(self, batch: TensorDictBase) -> dict[str, float]:
        """``collector=async``: how stale the batch is for the learner about to update on it: the mean and largest
        ``policy_lag`` (updates since the weights that collected each frame) and the spread of PPO's importance
        ratio pi_now / pi_collected over the batch before the first step (std, and the largest |ratio - 1|; both 0
        on-policy). Nothing for the other collectors, whose batches are on-policy by construction."""
        if LAG_KEY not in batch.keys():
            return {}
        lag = batch.get(LAG_KEY).float()
        log_prob = self.parts.actor.get_dist(batch).log_prob(batch.get("action"))
        ratio = (log_prob - batch.get("action_log_prob")).exp()
        values = torch.stack([lag.mean(), lag.max(), ratio.std(), (ratio - 1).abs().max()]).tolist()
        return dict(zip(("train/policy_lag", "train/policy_lag_max", "train/ratio_std", "train/ratio_max_deviation"),
                        values, strict=True))

    @torch.no_grad()
    def decouple(self, batch: TensorDictBase) -> dict[str, float]:
        """``collector=async``, after :meth:`prepare`: decoupled PPO (Hilton et al., "Batch size-invariance for policy
        optimization", 2022). The clip is taken around the learner's policy before this update (the proximal
        policy), not around the stale one that collected the batch: each frame's ``action_log_prob`` becomes the
        learner's, and its advantage is weighted by pi_learner / pi_collected (capped at :data:`STALE_WEIGHT_CAP`).
        Clipping around the collecting policy spends the clip's range on the staleness (FD-PPO on ``simple``: 72-99 %
        success after 49k frames where the decoupled update reaches 100 %; docs/guide/whole-machine.md). With
        ``algo.normalize_advantage`` the loss standardises the weighted advantages per minibatch, not the advantages
        before weighting as Hilton et al. do: the weights' spread (std 0.04-0.12 of a batch) enters the mean and
        scale, an approximation the measurement above includes. Returns ``train/stale_weight_capped``, the share of
        the batch's frames whose weight the cap cut (nothing for an on-policy batch)."""
        if LAG_KEY not in batch.keys():
            return {}
        log_prob = self.parts.actor.get_dist(batch).log_prob(batch.get("action"))
        ratio = (log_prob - batch.get("action_log_prob")).exp()
        batch.set("advantage", batch.get("advantage") * ratio.clamp(max=STALE_WEIGHT_CAP).unsqueeze(-1))
        batch.set("action_log_prob", log_prob)
        return {"train/stale_weight_capped": float((ratio > STALE_WEIGHT_CAP).float().mean())}

    def update(self, batch: TensorDictBase) -> dict[str, float]:
        """``algo.epochs`` passes of minibatch ClipPPOLoss steps over the batch; mean losses as floats.

        Each epoch visits every frame once in a fresh random order. Minibatches are indexed from the flat batch
        restricted to what the loss reads (5-6 entries of ~50), and the step's scalars are kept as tensors: the
        whole update syncs with the host once, at the end.
        """
        algo, parts = self.cfg.algo, self.parts
        data = batch.select(*parts.update_keys).reshape(-1)
        parameters = list(parts.actor.parameters()) + list(parts.critic.parameters())
        keys: list[str] = []
        steps: list[torch.Tensor] = []
        for _ in range(algo.epochs):
            for index in torch.randperm(data.shape[0], device=data.device).split(algo.minibatch_size):
                out = parts.loss_step(data[index])
                loss = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
                parts.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(parameters, algo.max_grad_norm, foreach=True)
                parts.optimizer.step()
                keys = keys or [key for key in LOSS_KEYS if key in out.keys()]
                scalars = [*(out[key].detach().float().mean() for key in keys), grad_norm, loss.detach()]
                steps.append(torch.stack(scalars))
        means = torch.stack(steps).mean(dim=0).tolist()  # the one host sync of the update
        values = dict(zip([*keys, "grad_norm"], means[:-1], strict=True))
        if not math.isfinite(means[-1]):  # a non-finite loss in any step makes the mean non-finite
            # The weights of this batch are not saved: the last checkpoint on disk is the last good one.
            raise FloatingPointError(f"non-finite loss at frame {self.frames} ({values}); the last good checkpoint "
                                     f"is {self.run_dir / 'checkpoints' / 'last.pt'}")
        return {f"train/{key}": value for key, value in values.items()}

    def compile_loss(self, batch: TensorDictBase) -> None:
        """algo.compile: compile the loss on one minibatch of ``batch`` (:func:`uav_rl.build.warm_up`)."""
        try:
            build.warm_up(self.parts, batch, minibatch_size=self.cfg.algo.minibatch_size)
        except build.CompileFailed:
            self.parts.collector.shutdown()  # multi_sync / ray workers do not outlive the error
            raise
        self.compile_pending = False

    def schedule(self) -> None:
        """Learning-rate annealing and the template's std decay, both functions of frames."""
        algo, progress = self.cfg.algo, min(self.frames / self.cfg.total_frames, 1.0)
        if algo.anneal_lr:
            for group, base in zip(self.parts.optimizer.param_groups, (algo.lr_actor, algo.lr_critic), strict=True):
                group["lr"] = base * max(1.0 - progress, 0.0)
        if algo.policy == "gaussian":
            decays = self.frames // algo.action_std_decay_frames
            std = max(algo.action_std_init - algo.action_std_decay * decays, algo.action_std_min)
            policy_scale(self.parts.actor).set_std(std)

    def log(self, batch: TensorDictBase, losses: dict[str, float], evaluation: dict[str, Any], bar: tqdm) -> None:
        metrics = step_metrics(batch, self.cfg, losses, evaluation, self.timer.last, self.parts.collector.curriculum_level())
        self.logger.log(metrics, self.frames)
        bar.update(batch.numel())
        history = self.evaluator.history
        bar.set_postfix(success=f"{history[-1]['success_rate']:.2f}" if history else "-",
                        train_success=f"{metrics.get('train/success_rate', float('nan')):.2f}",
                        fps=f"{metrics['collect_fps']:.0f}")

    def elapsed(self) -> float:  # seconds trained, over every resumed segment of the run
        return time.perf_counter() - self._clock_start

    def save(self) -> None:
        pending = None if self.evaluations is None else [s.state() for s in self.evaluations.pending]
        run_state.save_run(self.run_dir / "checkpoints" / "last.pt", cfg=self.cfg, parts=self.parts,
                           progress=self.progress, evaluator=self.evaluator, timer=self.timer, logger=self.logger,
                           pending_evaluations=pending)

    def _finish(self, bar: tqdm, *, complete: bool) -> dict[str, Any]:
        """The end of a run, finished or interrupted: checkpoint, evaluations, and (finished) summary and figures.
        A finished run waits here for the evaluations still in the evaluation process (its wall time counts the
        wait); an interrupted one keeps them pending in its checkpoint."""
        bar.close()
        if complete and self.evaluations is not None:
            with self.timer.phase("eval"):
                self.log_evaluations(wait=True)
            self.progress.wall_time_s = self.elapsed()
        self.save()
        self.parts.collector.shutdown()
        if self.evaluations is not None:
            self.evaluations.close()
        cfg, level = self.cfg, self.parts.collector.curriculum_level()
        summary = run_state.write_outputs(self.run_dir, cfg, progress=self.progress, evaluator=self.evaluator,
                                          timer=self.timer, curriculum_level=level, complete=complete,
                                          layout=self.layout.describe())
        if complete:
            plot_training_run(self.evaluator, cfg.eval, run_dir=self.run_dir, algo=cfg.algo.name,
                              title=f"{cfg.algo.name} on {cfg.env.map}, seed {cfg.seed}")
        self.logger.close()
        return summary


def train(cfg: TrainConfig, run_dir: Path, *, resume: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train with ``cfg``, writing every output under ``run_dir``; returns the summary.

    Raises:
        Interrupted: SIGTERM / SIGINT arrived; the checkpoint was written at the end of that batch.
    """
    return Trainer(cfg, run_dir, resume=resume).run()


def check_train(config: TrainConfig) -> dict[str, Any] | None:
    """What can be refused before training starts and reads files: the map, the logger, a resume (returned:
    last.pt's contents, read once), and the machine (the device, the collector's packages). The config's ranges
    were checked as it was built."""
    check_layout(config, build.resolve_device(config.device))
    load_map(config.env.map)
    if config.logger.backend == "tensorboard" and (missing := tensorboard_missing()):
        raise ConfigError(missing)
    return run_state.load_resume(config) if config.checkpoint.resume else None


def _train_and_report(config: TrainConfig, run_dir: Path, resume: dict[str, Any] | None) -> dict[str, Any]:
    summary = train(config, run_dir, resume=resume)
    print(run_state.finished_line(summary, run_dir), flush=True)
    return summary


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="config")
def main(cfg: DictConfig) -> float | None:
    code, summary = run_app(cfg, TrainConfig, _train_and_report, check=check_train)
    exit_on_failure(code)
    return run_state.objective(summary) if summary is not None else None


if __name__ == "__main__":
    main()
