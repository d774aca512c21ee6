"""``python -m uav_rl.distil [checkpoint=NAME] [iterations=10]``: the refiner distilled into the policy (DAgger).

Flown inside the refiner (``refine=true``) a policy's paths are ~1.5 % shorter, for ~3x the time of a decision:
the refiner is a teacher that can be queried in any state. DAgger (Ross, Gordon & Bagnell, AISTATS 2011) turns
it into a policy that flies those paths in one forward pass: each iteration flies the training map's UAVs, each
decision by the refiner with probability beta_i (``teacher_share * teacher_decay ** i``) and by the policy
otherwise, labels every state visited with the refiner's yaw rate, adds them to everything labelled so far, and
regresses the policy's deterministic yaw rate on all of it (mean squared error, rad/s). Since the policy flies its
own decisions more each iteration, the labels come from the states it reaches itself, not only the teacher's. It
flies them without the shield: its labels also cover the states a shield would have steered it away from (flying
the shielded policy instead is untried).

The refiner plans on the training env's geodesic field (a random pool's own; a fixed map marched with
``REFINE_FIELD``) and labels a state with the policy's own rate wherever that is within ``refine_slack`` m of the
best: the policy is corrected only where the lookahead finds a better way. The distilled policy keeps the starting
checkpoint's training config (env, observation, network, shield) and critic, so ``evaluate``, ``benchmark`` and
``fly`` read it as any other, flown as its config says (inside the shield if it was trained in one).

Writes into its run dir: ``checkpoints/best.pt`` (the best evaluation, success then shorter path, the starting
policy included), ``checkpoints/last.pt`` (the last iteration), ``distil.json`` (per iteration: the teacher's share,
labels, the share of states the teacher relabelled, the loss, seconds, the evaluation; rewritten after every
iteration, with ``"complete": false`` until the run ends) and ``distil.png``.

SIGTERM or Ctrl-C finishes the iteration under way (collect, fit, evaluate), then writes ``checkpoints/last.pt`` with
what an exact resume needs beside the policy (the optimiser, the labels kept, the generator, both envs' state and the
episodes in flight, the evaluations and best.pt's weights) and ``distil.json``, prints one line with the resume
override and exits 128 + the signal. ``resume=RUN/checkpoints/last.pt`` with the same overrides goes on from there and
ends with the files the uninterrupted run writes (bit for bit on the CPU).
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, NoReturn

import hydra
import torch
from omegaconf import DictConfig
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from uav_rl import build
from uav_rl import checkpoint as ckpt
from uav_rl.cli import command, exit_on_failure, run_app
from uav_rl.config import CONF_DIR, ConfigError, DistilConfig, register_configs
from uav_rl.config.checks import check
from uav_rl.evaluation import better, run_episodes
from uav_rl.flight import episode_envs, flight_policy, load_actor, refiner_for
from uav_rl.interrupt import GracefulStop, Interrupted
from uav_rl.label_ring import LabelRing
from uav_rl.plotting import plot_distillation
from uav_rl.run_logging import PhaseTimer
from uav_rl.run_state import first_difference

register_configs()

PHASES = ("collect", "fit", "eval")  # timed into distil.json's phase_time_s (wall seconds)
EVALUATION_KEYS = ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate", "path_length", "decision_path_length",
                   "shield_rate")
RESUME_KEY = "distil_resume"
"""The key of an interrupted run's last.pt that holds what an exact resume needs (the rest is the policy record)."""
RESUMABLE_CHANGES = ("resume", "iterations", "device", "num_threads", "progress")
"""The settings a resume may change (``iterations``: to at least those finished); any other must be the same."""
STOP_NOTICE = "this iteration and writing checkpoints/last.pt"


def settings(cfg: DistilConfig) -> dict[str, Any]:
    """The settings a distillation records (distil.json, the policy files): every field but ``resume``, so a
    resumed run's files are the uninterrupted run's."""
    return {key: value for key, value in asdict(cfg).items() if key != "resume"}


class Distiller:
    """The parts of one distillation; :meth:`run` is the loop.

    ``resume``: an interrupted run's last.pt contents (:func:`load_resume`), to go on from where it stopped.
    """

    def __init__(self, cfg: DistilConfig, run_dir: Path, record: ckpt.PolicyCheckpoint,
                 resume: dict[str, Any] | None = None) -> None:
        self.cfg, self.run_dir, self.start = cfg, run_dir, record
        torch.set_num_threads(cfg.num_threads)
        self.generator = torch.Generator().manual_seed(cfg.seed)
        device = build.resolve_device(cfg.device)
        self.source = record.source  # None for a record that was not read from a file
        self.name = record.name or "policy"  # as the user named it
        self.config = config = record.config
        # The training env, the student and the teacher over it; then the evaluation env, the student flown as it
        # was trained, and the refiner over a second copy of the starting policy (the teacher's own evaluation).
        self.env = build.make_env(config, num_envs=cfg.num_envs, seed=cfg.seed, device=device)
        self.actor = load_actor(record, self.env)
        planned = replace(config.env, uav_radius=config.env.uav_radius + cfg.shield_margin) if cfg.shield_margin else None
        self.teacher = refiner_for(self.env, slack=cfg.refine_slack, config=planned, drift=config.shield_drift)
        self.eval_seed = config.seed + config.eval.seed_offset
        self.eval_env = build.make_env(config, num_envs=episode_envs(cfg.eval_episodes), seed=self.eval_seed,
                                       device=device)
        self.refined_start = flight_policy(load_actor(record, self.eval_env), self.eval_env, shield=True, refine=True,
                                           slack=cfg.refine_slack, margin=cfg.shield_margin, drift=config.shield_drift)
        self.eval_policy = flight_policy(self.actor, self.eval_env, shield=config.shield)
        self.optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.labels = LabelRing(min(cfg.buffer, cfg.iterations * cfg.steps * cfg.num_envs))
        self.history: list[dict[str, Any]] = []
        self.best: dict[str, Any] | None = None
        self.best_actor: dict[str, torch.Tensor] = {}  # best.pt's weights and labels (kept for a resume)
        self.best_labels = 0
        self.teacher_evaluation: dict[str, Any] = {}
        self.done = 0  # iterations finished
        self.td: TensorDictBase | None = None  # the episodes in flight, between iterations
        self.timer = PhaseTimer(PHASES)
        self.wall_time_s = 0.0  # over every resumed segment
        self.resumed_from = None if resume is None else str(cfg.resume)
        if resume is not None:
            try:
                self.restore(resume, device)
            except (KeyError, TypeError, ValueError, RuntimeError) as error:  # a body that does not fit this run
                raise ckpt.CheckpointError(f"resume={cfg.resume!r}: its resume state does not fit this run "
                                           f"({type(error).__name__})") from None

    def share(self, iteration: int) -> float:
        """beta_i: the chance that the teacher flies a decision of iteration ``iteration`` (0-based)."""
        return self.cfg.teacher_share * self.cfg.teacher_decay ** iteration

    @torch.no_grad()
    def collect(self, td: TensorDictBase, share: float, bar: tqdm) -> tuple[TensorDictBase, float]:
        """``steps`` decisions of every UAV, each flown by the teacher with probability ``share``; every state
        is labelled. Returns the env's next tensordict and the share of decisions the teacher relabelled."""
        relabelled = torch.zeros((), dtype=torch.int64, device=self.env.device)
        with set_exploration_type(ExplorationType.DETERMINISTIC):
            for _ in range(self.cfg.steps):
                td = self.actor(td)
                label, changed = self.teacher(td)
                relabelled += changed.sum()
                self.labels.add(td.get("observation").clone(), label.clone())
                teacher_flies = torch.rand(label.shape, generator=self.generator).to(label.device) < share
                td.set("action", torch.where(teacher_flies, label, td.get("action")))
                _, td = self.env.step_and_maybe_reset(td)
                bar.update(1)
        return td, float(relabelled) / (self.cfg.steps * self.cfg.num_envs)

    def fit(self) -> float:
        """``epochs`` passes of minibatch regression over every label kept; the mean loss of the last pass."""
        losses: list[torch.Tensor] = []
        for _ in range(self.cfg.epochs):
            losses = []
            for observations, actions in self.labels.batches(self.cfg.minibatch_size, self.generator):
                with set_exploration_type(ExplorationType.DETERMINISTIC):
                    flown = self.actor(TensorDict({"observation": observations}, batch_size=[len(actions)]))
                loss = torch.nn.functional.mse_loss(flown.get("action"), actions)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                self.optimizer.step()
                losses.append(loss.detach())
        return float(torch.stack(losses).mean())

    def evaluate(self, policy: Any) -> dict[str, Any]:
        """``eval_episodes`` deterministic episodes of ``policy`` on the evaluation env, always the same ones."""
        self.eval_env.set_seed(self.eval_seed)
        metrics = run_episodes(self.eval_env, policy, episodes=self.cfg.eval_episodes).metrics()
        return {key: metrics[key] for key in EVALUATION_KEYS if key in metrics}

    def record(self, entry: dict[str, Any]) -> None:
        """Keep an iteration's entry; a better evaluation becomes ``best.pt``."""
        self.history.append(entry)
        if better(entry, self.best):
            self.best, record = entry, self.policy_record(entry)
            self.best_actor, self.best_labels = record.actor, self.labels.size
            ckpt.save_policy(self.run_dir / "checkpoints" / "best.pt", record)

    def policy_record(self, entry: dict[str, Any], *, actor: dict[str, torch.Tensor] | None = None,
                      labels: int | None = None) -> ckpt.PolicyCheckpoint:
        """A policy checkpoint (what every app reads): the starting one with this actor (or ``actor``'s weights)
        and how it was distilled."""
        record = ckpt.policy_record(self.config, self.actor, self.start.critic, frames=self.start.frames,
                                    evaluation=entry,
                                    distil={"source": self.name, "labels": self.labels.size if labels is None else labels,
                                            **settings(self.cfg)})
        return record if actor is None else replace(record, actor=actor)

    def run(self, stop: GracefulStop | None = None) -> dict[str, Any]:
        """The iterations still to do; ``stop``: a flag read between iterations (see :meth:`interrupt`).

        Raises:
            Interrupted: ``stop`` received a signal; last.pt and distil.json were written at the iteration's end.
        """
        cfg, timer = self.cfg, self.timer
        clock = time.perf_counter() - self.wall_time_s
        if self.td is None:  # a fresh run: the teacher and the start evaluated, the episodes begun
            with timer.phase("eval"):
                self.teacher_evaluation = self.evaluate(self.refined_start)
                self.record({"iteration": 0, "labels": 0, **self.evaluate(self.eval_policy)})
            self.td = self.env.reset()
        bar = tqdm(total=cfg.iterations * cfg.steps, initial=self.done * cfg.steps, unit="step",
                   disable=not cfg.progress, dynamic_ncols=True, desc=f"distil {self.name}")
        for iteration in range(self.done, cfg.iterations):
            self.wall_time_s = time.perf_counter() - clock
            if stop is not None and stop.received is not None:
                bar.close()
                self.interrupt(stop.received)
            ckpt.write_json(self.run_dir / "distil.json", self.summary(complete=False))  # the iterations so far
            share = self.share(iteration)
            with timer.phase("collect"):
                self.td, relabelled = self.collect(self.td, share, bar)
            with timer.phase("fit"):
                loss = self.fit()
            with timer.phase("eval"):
                evaluation = self.evaluate(self.eval_policy)
            self.record({"iteration": iteration + 1, "teacher_share": share, "labels": self.labels.size,
                         "relabelled": relabelled, "loss": loss, "collect_s": round(timer.last["collect"], 2),
                         "fit_s": round(timer.last["fit"], 2), **evaluation})
            self.done = iteration + 1
            path = "-" if evaluation["path_length"] is None else f"{evaluation['path_length']:.1f}"
            bar.set_postfix(success=f"{evaluation['success_rate']:.2f}", path=path, loss=f"{loss:.4f}")
        bar.close()
        assert self.best is not None
        self.wall_time_s = time.perf_counter() - clock
        ckpt.save_policy(self.run_dir / "checkpoints" / "last.pt", self.policy_record(self.history[-1]))
        summary = self.summary(complete=True)
        ckpt.write_json(self.run_dir / "distil.json", summary)
        plot_distillation(self.history, teacher=self.teacher_evaluation, path=self.run_dir / "distil.png",
                          title=f"{self.name} distilled from the refiner (slack {cfg.refine_slack:g} m)")
        return summary

    def summary(self, *, complete: bool) -> dict[str, Any]:
        """distil.json: the settings, the teacher's evaluation, the best and every iteration so far (and, until the
        run is complete, ``"complete": false``; a resumed run names the last.pt it went on from)."""
        return {"checkpoint": str(self.source), "name": self.name, "config": settings(self.cfg),
                "wall_time_s": round(self.wall_time_s, 1),
                "phase_time_s": {k: round(v, 2) for k, v in self.timer.total.items()},
                "teacher": self.teacher_evaluation, "best": self.best, "iterations": self.history,
                **({} if complete else {"complete": False}),
                **({} if self.resumed_from is None else {"resumed_from": self.resumed_from})}

    def interrupt(self, signum: int) -> NoReturn:
        """Write last.pt (the policy, and what a resume needs) and distil.json at this iteration boundary, then
        raise :class:`~uav_rl.interrupt.Interrupted`, whose one line says how to resume."""
        last = self.run_dir / "checkpoints" / "last.pt"
        record = self.policy_record(self.history[-1])
        ckpt.save_policy(last, replace(record, extra={**record.extra, RESUME_KEY: self.resume_state()}))
        ckpt.write_json(self.run_dir / "distil.json", self.summary(complete=False))
        raise Interrupted(signum, app="uav_rl.distil", stopped=f"after iteration {self.done} of {self.cfg.iterations}",
                          kept=f"{last} and {self.run_dir / 'distil.json'}", resume=f"resume={last}")

    def resume_state(self) -> dict[str, Any]:
        """What an exact resume needs beyond the policy: plain containers and tensors (a checkpoint's contents)."""
        assert self.td is not None
        return {"settings": settings(self.cfg), "iterations_done": self.done, "optimizer": self.optimizer.state_dict(),
                "labels": self.labels.state_dict(), "generator": self.generator.get_state(),
                "env": dict(self.env.state_dict()), "in_flight": self.td.to_dict(),  # the episodes under way
                "eval_env": dict(self.eval_env.state_dict()),  # its curriculum, if any, goes on across evaluations
                "history": self.history, "best": self.best, "best_actor": self.best_actor,
                "best_labels": self.best_labels, "teacher": self.teacher_evaluation,
                "phase_time_s": dict(self.timer.total), "wall_time_s": self.wall_time_s}

    def restore(self, state: dict[str, Any], device: torch.device) -> None:
        """Load an interrupted run's last.pt contents (:func:`load_resume`) and write its best.pt here."""
        resume = state[RESUME_KEY]
        self.actor.load_state_dict(state["actor"])
        self.optimizer.load_state_dict(resume["optimizer"])
        self.labels.load_state_dict(resume["labels"], device)
        self.generator.set_state(resume["generator"])
        self.env.load_state_dict(resume["env"])
        self.eval_env.load_state_dict(resume["eval_env"])
        self.td = TensorDict(resume["in_flight"], batch_size=[self.cfg.num_envs]).to(device)
        self.history, self.best, self.teacher_evaluation = resume["history"], resume["best"], resume["teacher"]
        self.best_actor, self.best_labels = resume["best_actor"], resume["best_labels"]
        self.done = resume["iterations_done"]
        self.timer.total.update(resume["phase_time_s"])
        self.wall_time_s = resume["wall_time_s"]
        # best.pt as the uninterrupted run has it, in this run dir (recorded with this run's settings).
        ckpt.save_policy(self.run_dir / "checkpoints" / "best.pt",
                         self.policy_record(self.best, actor=self.best_actor, labels=self.best_labels))


def distil(cfg: DistilConfig, run_dir: Path, inputs: tuple[ckpt.PolicyCheckpoint, dict[str, Any] | None], *,
           stop: GracefulStop | None = None) -> dict[str, Any]:
    """Distil the refiner into ``cfg.checkpoint``'s policy (``inputs``: :func:`check_distil`'s), writing every
    output under ``run_dir``; ``stop``: the signal flag read between iterations.

    Raises:
        Interrupted: ``stop`` received a signal; last.pt and distil.json were written at the iteration's end.
    """
    record, resume = inputs
    summary = Distiller(cfg, run_dir, record, resume).run(stop)
    print(finished_line(summary, run_dir), flush=True)
    return summary


def finished_line(summary: dict[str, Any], run_dir: Path) -> str:
    """The line a finished distillation prints: the evaluation before, at its best, and the teacher's."""
    def described(entry: dict[str, Any]) -> str:
        path = "no success" if entry["path_length"] is None else f"{entry['path_length']:.1f} m"
        return f"{100 * entry['success_rate']:.1f} %, {path}"

    start, best, teacher = summary["iterations"][0], summary["best"], summary["teacher"]
    return (f"distilled {summary['name']} in {summary['wall_time_s']:.0f} s "
            f"({summary['iterations'][-1]['labels']} labels): {described(start)} -> best at iteration "
            f"{best['iteration']}: {described(best)} (the refiner over the start: {described(teacher)}) -> {run_dir} "
            "(distil.json, distil.png, checkpoints/best.pt, checkpoints/last.pt)")


def check_distil(cfg: DistilConfig) -> tuple[ckpt.PolicyCheckpoint, dict[str, Any] | None]:
    """The files: the checkpoint to start from and, with ``resume``, the interrupted run's last.pt (each read once,
    returned)."""
    build.resolve_device(cfg.device)  # cuda on a machine without one: refused before anything runs
    record = ckpt.load_policy(cfg.checkpoint)
    return record, load_resume(cfg, record) if cfg.resume is not None else None


RESUME_PARTS = ("settings", "iterations_done", "optimizer", "labels", "generator", "env", "in_flight", "eval_env",
                "history", "best", "best_actor", "best_labels", "teacher", "phase_time_s", "wall_time_s")


def load_resume(cfg: DistilConfig, record: ckpt.PolicyCheckpoint) -> dict[str, Any]:
    """``resume``'s last.pt, checked against ``cfg`` and the starting ``record``: the same settings but those of
    :data:`RESUMABLE_CHANGES`, at least the iterations it finished, and the same starting policy's config.

    Raises:
        ConfigError: not an interrupted distillation's last.pt, or settings that differ from its.
        CheckpointError: the file cannot be read, or its resume state is malformed.
    """
    label = f"resume={cfg.resume!r}"
    try:
        state = ckpt.load_checkpoint(cfg.resume, prefer=("last.pt",))
    except ckpt.CheckpointError as error:  # its message names the file as a checkpoint=
        raise ckpt.CheckpointError(f"resume={str(error).removeprefix('checkpoint=')}") from None
    resume = state.get(RESUME_KEY)
    if resume is None:
        raise ConfigError(f"{label}: holds no stopped distillation (a policy, or the last.pt of one that finished); "
                          "resume from the checkpoints/last.pt that a distillation stopped by a signal wrote")
    missing = [key for key in RESUME_PARTS if not isinstance(resume, dict) or key not in resume]
    if missing or "actor" not in state or "config" not in state:
        raise ckpt.CheckpointError(f"{label}: its resume state is incomplete (missing "
                                   f"{', '.join(missing or ['actor or config'])})")
    difference = first_difference(resume["settings"], settings(cfg), RESUMABLE_CHANGES)
    if difference is not None:
        key, old, new = difference
        raise ConfigError(f"{key}={new!r}: differs from the stopped run's {key}={old!r}; resume with its overrides "
                          f"(only {', '.join(RESUMABLE_CHANGES[1:])} may change)")
    done = resume["iterations_done"]
    check(cfg.iterations >= done, "iterations", cfg.iterations,
          f"at least the {done} iterations the stopped run finished ({label})")
    if ckpt.config_as_dict(ckpt.stored_train_config(state["config"], label=label)) != ckpt.config_as_dict(record.config):
        raise ConfigError(f"checkpoint={cfg.checkpoint!r}: its training config is not the one the stopped run "
                          f"started from ({label})")
    return state


@command
@hydra.main(version_base=None, config_path=CONF_DIR, config_name="distil")
def main(cfg: DictConfig) -> None:
    with GracefulStop(STOP_NOTICE) as stop:  # from the start: Ctrl-C anywhere in the app is one line
        code, _ = run_app(cfg, DistilConfig, functools.partial(distil, stop=stop), check=check_distil)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
