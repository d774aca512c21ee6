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
labels, the share of states the teacher relabelled, the loss, seconds, the evaluation) and ``distil.png``.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig
from tensordict import TensorDict, TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm import tqdm

from uav_rl import build
from uav_rl import checkpoint as ckpt
from uav_rl.cli import exit_on_failure, run_app
from uav_rl.config import CONF_DIR, DistilConfig, register_configs
from uav_rl.evaluation import better, run_episodes
from uav_rl.flight import flight_policy, load_actor, refiner_for
from uav_rl.plotting import plot_distillation
from uav_rl.run_logging import PhaseTimer

register_configs()

PHASES = ("collect", "fit", "eval")  # timed into distil.json's phase_time_s (wall seconds)
EVALUATION_KEYS = ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate", "path_length",
                   "shield_rate")


class LabelRing:
    """The aggregated data set (a ring buffer): observations and the teacher's yaw rates, the oldest dropped past ``capacity``."""

    def __init__(self, capacity: int) -> None:
        self.capacity, self.size, self._next = capacity, 0, 0
        self.observations: torch.Tensor | None = None
        self.actions: torch.Tensor | None = None

    def add(self, observations: torch.Tensor, actions: torch.Tensor) -> None:
        if self.observations is None or self.actions is None:
            self.observations = observations.new_empty(self.capacity, *observations.shape[1:])
            self.actions = actions.new_empty(self.capacity, *actions.shape[1:])
        rows = torch.arange(self._next, self._next + observations.shape[0], device=observations.device) % self.capacity
        self.observations[rows], self.actions[rows] = observations, actions
        self._next = int(rows[-1]) + 1 if rows.numel() else self._next
        self.size = min(self.size + observations.shape[0], self.capacity)

    def kept(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The observations and labels kept, ``[size, ...]`` each (in storage order)."""
        assert self.observations is not None and self.actions is not None
        return self.observations[: self.size], self.actions[: self.size]

    def batches(self, size: int, generator: torch.Generator) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Every kept label once, in minibatches of ``size`` in a random order."""
        assert self.observations is not None and self.actions is not None
        order = torch.randperm(self.size, generator=generator).to(self.observations.device)
        return [(self.observations[i], self.actions[i]) for i in order.split(size)]


class Distiller:
    """The parts of one distillation; :meth:`run` is the loop."""

    def __init__(self, cfg: DistilConfig, run_dir: Path, record: ckpt.PolicyCheckpoint) -> None:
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
        self.teacher = refiner_for(self.env, slack=cfg.refine_slack)
        self.eval_seed = config.seed + config.eval.seed_offset
        self.eval_env = build.make_env(config, num_envs=cfg.eval_episodes, seed=self.eval_seed, device=device)
        self.refined_start = flight_policy(load_actor(record, self.eval_env), self.eval_env, shield=True, refine=True,
                                           slack=cfg.refine_slack)
        self.eval_policy = flight_policy(self.actor, self.eval_env, shield=config.shield)
        self.optimizer = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.labels = LabelRing(min(cfg.buffer, cfg.iterations * cfg.steps * cfg.num_envs))
        self.history: list[dict[str, Any]] = []
        self.best: dict[str, Any] | None = None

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
        metrics = run_episodes(self.eval_env, policy).metrics()
        return {key: metrics[key] for key in EVALUATION_KEYS if key in metrics}

    def record(self, entry: dict[str, Any]) -> None:
        """Keep an iteration's entry; a better evaluation becomes ``best.pt``."""
        self.history.append(entry)
        if better(entry, self.best):
            self.best = entry
            ckpt.save_policy(self.run_dir / "checkpoints" / "best.pt", self.policy_record(entry))

    def policy_record(self, entry: dict[str, Any]) -> ckpt.PolicyCheckpoint:
        """A policy checkpoint (what every app reads): the starting one with this actor and how it was distilled."""
        return ckpt.policy_record(self.config, self.actor, self.start.critic, frames=self.start.frames,
                                  evaluation=entry,
                                  distil={"source": self.name, "labels": self.labels.size, **asdict(self.cfg)})

    def run(self) -> dict[str, Any]:
        cfg, start, timer = self.cfg, time.perf_counter(), PhaseTimer(PHASES)
        with timer.phase("eval"):
            teacher = self.evaluate(self.refined_start)
            self.record({"iteration": 0, "labels": 0, **self.evaluate(self.eval_policy)})
        td = self.env.reset()
        bar = tqdm(total=cfg.iterations * cfg.steps, unit="step", disable=not cfg.progress, dynamic_ncols=True,
                   desc=f"distil {self.name}")
        for iteration in range(cfg.iterations):
            share = self.share(iteration)
            with timer.phase("collect"):
                td, relabelled = self.collect(td, share, bar)
            with timer.phase("fit"):
                loss = self.fit()
            with timer.phase("eval"):
                evaluation = self.evaluate(self.eval_policy)
            self.record({"iteration": iteration + 1, "teacher_share": share, "labels": self.labels.size,
                         "relabelled": relabelled, "loss": loss, "collect_s": round(timer.last["collect"], 2),
                         "fit_s": round(timer.last["fit"], 2), **evaluation})
            path = "-" if evaluation["path_length"] is None else f"{evaluation['path_length']:.1f}"
            bar.set_postfix(success=f"{evaluation['success_rate']:.2f}", path=path, loss=f"{loss:.4f}")
        bar.close()
        assert self.best is not None
        ckpt.save_policy(self.run_dir / "checkpoints" / "last.pt", self.policy_record(self.history[-1]))
        summary = {"checkpoint": str(self.source), "name": self.name, "config": asdict(cfg),
                   "wall_time_s": round(time.perf_counter() - start, 1),
                   "phase_time_s": {k: round(v, 2) for k, v in timer.total.items()},
                   "teacher": teacher, "best": self.best, "iterations": self.history}
        ckpt.write_json(self.run_dir / "distil.json", summary)
        plot_distillation(self.history, teacher=teacher, path=self.run_dir / "distil.png",
                          title=f"{self.name} distilled from the refiner (slack {cfg.refine_slack:g} m)")
        return summary


def distil(cfg: DistilConfig, run_dir: Path, record: ckpt.PolicyCheckpoint) -> dict[str, Any]:
    """Distil the refiner into ``record``'s policy (``cfg.checkpoint``), writing every output under ``run_dir``."""
    summary = Distiller(cfg, run_dir, record).run()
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


def check_distil(cfg: DistilConfig) -> ckpt.PolicyCheckpoint:
    """The file: the checkpoint to start from (read once, returned)."""
    return ckpt.load_policy(cfg.checkpoint)


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="distil")
def main(cfg: DictConfig) -> None:
    code, _ = run_app(cfg, DistilConfig, distil, check=check_distil)
    exit_on_failure(code)


if __name__ == "__main__":
    main()
