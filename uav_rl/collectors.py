"""Where training batches come from: the ``collector`` config group behind one small interface.

``collector=single`` steps the training env in the trainer's process (TorchRL's ``Collector``);
``collector=async`` steps it in one process of its own (TorchRL's ``MultiAsyncCollector`` with one worker): the
env collects batch k + 1 while the learner updates on batch k, with the weights the learner had when it asked for
batch k (so every batch but the first is one update stale: ``policy_lag``, docs/guide/whole-machine.md);
``collector=auto`` (the default) is ``single``, with evaluations in a process of their own where a core is spare
(:func:`resolve_layout`); ``collector=multi_sync collector.num_workers=W`` steps W envs of ``env.num_envs / W`` UAVs each in W worker
processes (TorchRL's ``MultiSyncCollector``; worker w is seeded ``seed + w * WORKER_SEED_STRIDE``), their
batches concatenated along the env dimension; ``collector=ray`` makes the same split over W Ray actors (TorchRL's
``RayCollector``, each actor one ``Collector``), on a local Ray instance or the cluster at
``collector.ray_address``. ``uav_rl.build.build_collector`` makes each; the trainer
sees only :class:`Collection`: iterate for ``[env.num_envs, T]`` batches, push the policy's weights after every update, ``state_dict`` /
``load_state_dict`` for checkpoints, ``shutdown``.

What a resume restores:

* ``single``: exactly the uninterrupted run. The state holds the env's (its generator and layout pool) and the
  episodes in flight (the collector's carry-over tensordict, the one private attribute read here, checked
  against torchrl 0.15).
* ``async``: the learner exactly; the batch in flight is dropped and the env process starts fresh episodes,
  reseeded with ``seed + frames``, as below.
* ``multi_sync`` and ``ray``: the learner exactly (weights, optimiser, RNG, counters, schedules), not the
  workers' episodes: TorchRL's multi-process and Ray collectors do not serialise their workers' episodes in
  flight, so the resumed workers start fresh episodes, reseeded with ``seed + frames`` (a new stream, not a
  replay of the first one).
"""

from __future__ import annotations

import importlib.util
import multiprocessing
import os
import re
import signal
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from uav_rl.config import ConfigError, TrainConfig
from uav_rl.interrupt import RunFailed, resume_hint

WORKER_SEED_STRIDE = 1_000_003
"""Seed offset between collector workers (large, so the workers of seed s never reuse the seeds of a sweep s, s+1, ...)."""
LAG_KEY = "policy_lag"
"""``collector=async``: the batch entry ``[N, T]`` holding, per frame, the updates the learner has made since the
weights that collected it (0: on-policy)."""


def usable_cores() -> int:
    """The cores this process may run on: its CPU affinity (which ``taskset`` and cgroup cpusets narrow)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class Layout:
    """Where a run's work goes: who steps the env (``collector``, never ``auto``) and whether evaluations fly in a
    process of their own (``background_evaluation``). summary.json reports it under ``layout``."""

    collector: str
    background_evaluation: bool

    def describe(self) -> dict[str, Any]:
        return {"collector": self.collector,
                "evaluation": "background process" if self.background_evaluation else "in the trainer's process"}


def resolve_layout(config: TrainConfig, device: torch.device, *, cores: int | None = None) -> Layout:
    """``collector=auto`` and ``eval.background=null`` for this machine: the evaluation process takes a core beside
    the learner's ``num_threads`` where there is one to spare (``cores``, default :func:`usable_cores`) and the run is
    on the CPU; the env stays in the trainer's process (``single``): ``async``'s one-update-stale batches cost FD-PPO
    more frames to 97.5 % than the overlap saves in wall time (docs/guide/whole-machine.md, "Learning with stale
    batches"), so it is asked for, never picked."""
    spare = ((usable_cores() if cores is None else cores) > config.num_threads and device.type == "cpu"
             and not multiprocessing.current_process().daemon)  # a daemonic process may not start processes
    kind = config.collector.kind
    if kind == "auto":
        kind = "single"
    background = config.eval.background
    return Layout(kind, spare if background is None else background)


def check_layout(config: TrainConfig, device: torch.device) -> None:
    """Refuse a layout this machine cannot run: ``ray`` without ray installed, ``async`` or background evaluation
    off the CPU (both fly on the CPU beside the learner). A check of the machine, made when a run starts, not of
    the config (a checkpoint trained on a Ray cluster flies anywhere)."""
    check_available(config.collector.kind)
    if multiprocessing.current_process().daemon and (config.collector.kind == "async" or config.eval.background):
        raise ConfigError("collector=async and eval.background=true start processes, which a daemonic process (this "
                          "one) may not: use collector=single eval.background=false (or auto and null)")
    if device.type != "cpu":
        if config.collector.kind == "async":
            raise ConfigError(f"collector=async steps the env on the CPU beside the learner: with device={device} use "
                              "collector=single (or auto)")
        if config.eval.background:
            raise ConfigError(f"eval.background=true flies evaluations on the CPU: with device={device} use "
                              "eval.background=false (or null)")


def check_available(kind: str) -> None:
    """Refuse a collector this machine cannot start (``ray`` without ray installed): a check of the machine, made
    when a run starts, not of the config (a checkpoint trained on a Ray cluster flies anywhere)."""
    if kind == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("collector=ray needs ray: pip install 'uav-rl[cluster]'")


class WorkerDied(RuntimeError):
    """A collector worker process ended during collection."""


class CollectorFailed(RunFailed):
    """A collector worker died; the message names it and the last checkpoint (untouched)."""

    @classmethod
    def of(cls, error: WorkerDied, frames: int, last: Path) -> CollectorFailed:
        """The failure of ``error`` at ``frames``, naming ``last`` (the run's last.pt) if it was written."""
        return cls(f"{error} at frame {frames}; {resume_hint(last)}")


class Collection:
    """A TorchRL collector seen through the calls the trainer makes."""

    def __init__(self, collector: Any, kind: str, env: EnvBase | None = None) -> None:
        self.collector, self.kind, self.env = collector, kind, env
        self._batches: Iterator[TensorDictBase] | None = None
        self.updates = 0
        """async: the learner's updates since this collector started (:meth:`update_policy_weights_` counts them)."""
        self._pushed: list[int] = []  # async: the learner's updates behind each weight version sent, oldest first
        self._shut_down = False
        if kind == "ray":
            self._actor_ids = [actor._actor_id.hex() for actor in collector.remote_collectors]

    def __iter__(self) -> Iterator[TensorDictBase]:
        while True:
            yield self.next_batch()

    def curriculum_level(self) -> float | None:
        """``env.curriculum``'s level where the training env is in this process (``single``); None when there is
        no curriculum or each worker keeps its own."""
        env = self.env
        return env.curriculum_level if env is not None and env.config.curriculum.enabled else None

    def next_batch(self) -> TensorDictBase:
        """The next ``[N, T]`` batch.

        Raises:
            WorkerDied: a worker process of ``multi_sync`` ended (the message names it and its exit code).
        """
        if self._batches is None:
            self._batches = iter(self.collector)
        if self.kind == "ray":
            return self._next_ray_batch()
        if self.kind == "async":
            return self._next_async_batch()
        return self._next_local_batch()

    def _next_async_batch(self) -> TensorDictBase:
        """The env process's batch with :data:`LAG_KEY`. TorchRL sends the learner's weights each time it hands a
        batch over (``update_at_each_batch``), before the env process starts the next one, and tags each frame with
        the weight version that collected it (``track_policy_version``): every version sent during this call
        carries the learner's current updates."""
        before = self.collector.policy_version
        batch = self._next_local_batch()
        self._pushed += [self.updates] * (self.collector.policy_version - before)
        version = batch.get(("next", "policy_version"))
        collected_with = torch.tensor(self._pushed, device=version.device)[(version - 1).clamp(min=0)]
        batch.set(LAG_KEY, self.updates - collected_with)
        return batch

    def _next_local_batch(self) -> TensorDictBase:
        assert self._batches is not None
        try:
            return next(self._batches)
        except (RuntimeError, OSError, EOFError, ValueError) as error:
            if self.kind == "single":
                raise
            # torchrl 0.15 reports "At least one process failed: worker 1 (exit code -9)" once its health check sees
            # the death, after terminating the other workers. On a slow machine that check itself can fail first
            # (it closes a terminated worker 0.1 s later: ValueError "Cannot close a process while it is still
            # running"), and a message to the dead worker's pipe can fail as a BrokenPipeError: then the processes
            # are asked.
            dead = re.findall(r"worker \d+ \(exit code -?\d+\)", str(error)) or self._dead_workers()
            if not dead:
                raise
            raise WorkerDied(f"collector {', '.join(dead)} ended during collection") from error

    def _dead_workers(self) -> list[str]:
        """``worker i (exit code c)`` for each worker process of ``multi_sync`` that has ended, leaving out those
        torchrl terminated (SIGTERM) because another one had (unless all were)."""
        procs = getattr(self.collector, "procs", [])
        ended = [(i, p.exitcode) for i, p in enumerate(procs) if not getattr(p, "_closed", False) and not p.is_alive()]
        causes = [(i, code) for i, code in ended if code != -signal.SIGTERM] or ended
        return [f"worker {i} (exit code {code})" for i, code in causes]

    def _next_ray_batch(self) -> TensorDictBase:
        """RayCollector stacks its actors' ``[N / W, T]`` batches to ``[W, N / W, T]``: flattened to ``[N, T]``."""
        import ray

        assert self._batches is not None
        try:
            batch = next(self._batches)
        except ray.exceptions.RayActorError as error:
            ids = self._actor_ids  # (the collector has let go of its actors by now)
            name = f"worker {ids.index(error.actor_id)}" if error.actor_id in ids else "a worker"
            raise WorkerDied(f"collector {name} (Ray actor) ended during collection") from error
        return batch.reshape(-1, *batch.shape[2:])

    def update_policy_weights_(self, policy: torch.nn.Module) -> None:
        """Send ``policy``'s weights to whoever steps the env (a no-op copy for ``single``: the same module; for
        ``async`` a count: TorchRL sends them as it hands the next batch over, so a batch never changes weights
        midway and same-seed runs reproduce)."""
        self.updates += 1
        if self.kind == "async":
            return
        if self.kind == "ray":
            self.collector.update_policy_weights_()  # its updater holds a view of these weights (ObjectStoreWeights)
        elif self.kind != "single":
            self.collector.update_policy_weights_(policy)

    def state_dict(self) -> dict[str, Any]:
        if self.kind == "single":
            assert self.env is not None
            return {"env_state": dict(self.env.state_dict()),
                    "carrier": self.collector._carrier.to_dict()}  # a plain nested dict: checkpoints hold no TensorDict
        if self.kind == "async":
            # Nothing of the env process: asking it mid-batch would cost the batch (torchrl drops a rollout when a
            # message arrives during it), and a resume starts fresh episodes anyway.
            return {"collector_kind": "async"}
        return {"collector_state": self.collector.state_dict()}

    def load_state_dict(self, state: dict[str, Any], *, device: torch.device, frames: int, seed: int) -> None:
        if self.kind == "async":
            self.collector.set_seed(seed + frames)  # the env process's env and its action generator
            return
        if self.kind == "single" and "env_state" not in state and ("collector_state" in state
                                                                   or state.get("collector_kind") == "async"):
            # Written by the env process of collector=async: fresh episodes, reseeded as multi_sync's.
            self.collector.set_seed(seed + frames)
            self.collector.reset()
            return
        if self.kind == "single":
            assert self.env is not None
            if "env_state" not in state:
                raise ConfigError("checkpoint.resume: the checkpoint predates the world-in-the-tensordict env (no "
                                  "env_state); start a new run, or evaluate it (its policy still loads)")
            carrier = self.collector._carrier
            carrier.update(TensorDict(state["carrier"], batch_size=carrier.batch_size).to(device))
            self.env.load_state_dict(state["env_state"])
            return
        if "collector_state" not in state:
            written = state.get("collector_kind", "single")
            raise ConfigError(f"checkpoint.resume: the checkpoint was written with collector={written}; resume it with "
                              f"collector={written} (collector={self.kind} keeps other state)")
        self.collector.load_state_dict(state["collector_state"])
        self.collector.set_seed(seed + frames)

    def shutdown(self) -> None:
        """Stop the collector (again: nothing)."""
        if self._shut_down:
            return
        self._shut_down = True
        threads = torch.get_num_threads()
        self.collector.shutdown()  # ray: also shuts down a local Ray instance the collector started
        # torchrl 0.15's multi-process collectors give this process their workers' threads back as they shut down
        # (torch.set_num_threads(threads + workers)): the trainer's num_threads stays what it asked for.
        torch.set_num_threads(threads)


__all__ = ["LAG_KEY", "WORKER_SEED_STRIDE", "Collection", "Layout", "WorkerDied", "check_layout", "resolve_layout",
           "usable_cores"]
