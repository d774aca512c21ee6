"""Where training batches come from: the ``collector`` config group behind one small interface.

``collector=single`` steps the training env in the trainer's process (TorchRL's ``Collector``);
``collector=multi_sync collector.num_workers=W`` steps W envs of ``env.num_envs / W`` UAVs each in W worker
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
* ``multi_sync`` and ``ray``: the learner exactly (weights, optimiser, RNG, counters, schedules), not the
  workers' episodes: TorchRL's multi-process and Ray collectors do not serialise their workers' episodes in
  flight, so the resumed workers start fresh episodes, reseeded with ``seed + frames`` (a new stream, not a
  replay of the first one).
"""

from __future__ import annotations

import importlib.util
import re
import signal
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from uav_rl.config import ConfigError
from uav_rl.interrupt import RunFailed

WORKER_SEED_STRIDE = 1_000_003
"""Seed offset between collector workers (large, so the workers of seed s never reuse the seeds of a sweep s, s+1, ...)."""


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
        where = (f"the last checkpoint {last} is intact: resume with checkpoint.resume={last}" if last.is_file()
                 else "no checkpoint was written yet")
        return cls(f"{error} at frame {frames}; {where}")


class Collection:
    """A TorchRL collector seen through the calls the trainer makes."""

    def __init__(self, collector: Any, kind: str, env: EnvBase | None = None) -> None:
        self.collector, self.kind, self.env = collector, kind, env
        self._batches: Iterator[TensorDictBase] | None = None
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
        """Send ``policy``'s weights to whoever steps the env (a no-op copy for ``single``: the same module)."""
        if self.kind == "ray":
            self.collector.update_policy_weights_()  # its updater holds a view of these weights (ObjectStoreWeights)
        elif self.kind != "single":
            self.collector.update_policy_weights_(policy)

    def state_dict(self) -> dict[str, Any]:
        if self.kind == "single":
            assert self.env is not None
            return {"env_state": dict(self.env.state_dict()),
                    "carrier": self.collector._carrier.to_dict()}  # a plain nested dict: checkpoints hold no TensorDict
        return {"collector_state": self.collector.state_dict()}

    def load_state_dict(self, state: dict[str, Any], *, device: torch.device, frames: int, seed: int) -> None:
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
            raise ConfigError(f"checkpoint.resume: the checkpoint was written with collector=single; resume it with "
                              f"collector=single (collector={self.kind} keeps other state)")
        self.collector.load_state_dict(state["collector_state"])
        self.collector.set_seed(seed + frames)

    def shutdown(self) -> None:
        self.collector.shutdown()  # ray: also shuts down a local Ray instance the collector started


__all__ = ["WORKER_SEED_STRIDE", "Collection", "WorkerDied"]
