"""Evaluations in a process of their own (``eval.background``), off the trainer's critical path.

At an evaluation's frame count the trainer takes a :class:`Snapshot` of the weights and trains on; the process
flies the evaluation's episodes with those weights (:func:`uav_rl.evaluation.evaluation_episodes`, the flight an
in-process evaluation makes) and sends them back; the trainer books them in frame order with its
:class:`~uav_rl.evaluation.Evaluator`, so ``evaluations.json``, ``frames_to_target`` and ``best.pt`` (made from the
snapshot: the weights at that frame) mean what they mean in-process. The trainer waits for them only at the end;
a checkpoint holds the snapshots whose evaluations are not back yet, and a resume flies them again.

The process is forked (no seconds of imports before its first evaluation) before the trainer starts the env
process, its logger's threads or a field marcher, and builds its own evaluation env (geodesic fields marched in
it: a marcher's state does not survive a fork) and actor. It flies with one torch thread; with ``num_threads=1``
its episodes are the in-process ones bit for bit. If it dies, the run stops with one line naming it and the last
checkpoint (:class:`EvaluationFailed`).
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import signal
from collections import deque
from dataclasses import dataclass, fields, replace
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import torch

from uav_rl.cli import first_line
from uav_rl.config import TrainConfig
from uav_rl.env.maps import map_from_dict
from uav_rl.evaluation import EpisodeResults, evaluation_episodes
from uav_rl.flight import episode_envs, flight_policy, make_env
from uav_rl.interrupt import RunFailed, resume_hint
from uav_rl.models import build_actor

POLL_S = 0.2
"""Seconds between checks that the process is alive while the trainer waits for it (at the end of a run)."""


class EvaluationFailed(RunFailed):
    """The evaluation process died or failed; the message names it and the last checkpoint (untouched)."""


@dataclass(frozen=True)
class Snapshot:
    """The weights an evaluation flies: taken at ``frames``, after ``wall_time_s`` seconds trained."""

    frames: int
    wall_time_s: float
    actor: dict[str, torch.Tensor]
    critic: dict[str, torch.Tensor]

    @classmethod
    def of(cls, actor: torch.nn.Module, critic: torch.nn.Module, *, frames: int, wall_time_s: float) -> Snapshot:
        def copy(module: torch.nn.Module) -> dict[str, torch.Tensor]:
            return {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}

        return cls(frames, wall_time_s, copy(actor), copy(critic))

    def state(self) -> dict[str, Any]:
        """As a checkpoint holds it (plain containers and tensors)."""
        return {"frames": self.frames, "wall_time_s": self.wall_time_s, "actor": self.actor, "critic": self.critic}


class EvaluationProcess:
    """One process flying the evaluations of :class:`Snapshot` s in the order they were submitted.

    ``last_checkpoint``: the run's last.pt, named when the process fails.
    """

    def __init__(self, cfg: TrainConfig, *, last_checkpoint: Path) -> None:
        methods = multiprocessing.get_all_start_methods()
        context: Any = multiprocessing.get_context("fork" if "fork" in methods else "spawn")  # (typeshed: no Process)
        self._conn, child = context.Pipe()
        # Daemonic: it never outlives the trainer, however the trainer ends.
        self.process = context.Process(target=serve, args=(child, cfg), name="uav-rl evaluation", daemon=True)
        self.process.start()
        child.close()
        self.last_checkpoint = last_checkpoint
        self.pending: deque[Snapshot] = deque()
        """Submitted, not yet back, oldest first; only the first is in the pipe."""

    def submit(self, snapshot: Snapshot) -> None:
        """Queue ``snapshot``'s evaluation (returns at once). One snapshot is in the pipe at a time, the next sent
        when its predecessor's episodes are back: a queue of snapshots in the pipe would fill it while the process
        waits to send a reply nobody reads (a deadlock)."""
        self.pending.append(snapshot)
        if len(self.pending) == 1:
            self._send(snapshot)

    def _send(self, snapshot: Snapshot) -> None:
        try:
            self._conn.send_bytes(_to_bytes({"actor": snapshot.actor}))
        except OSError as error:  # a broken pipe: the process has ended
            raise self._failure(snapshot.frames) from error

    def finished(self, *, frames: int, wait: bool = False) -> list[tuple[Snapshot, EpisodeResults]]:
        """The evaluations back by now (``wait``: every pending one), oldest first, each with its snapshot.

        Raises:
            EvaluationFailed: the process ended or failed (``frames``: where the trainer is, for the message).
        """
        done = []
        while self.pending:
            if not self._ready(frames, wait=wait):
                break
            try:
                reply = torch.load(io.BytesIO(self._conn.recv_bytes()), weights_only=True)
            except (EOFError, OSError) as error:
                raise self._failure(frames) from error
            snapshot = self.pending.popleft()
            if "error" in reply:
                raise EvaluationFailed(f"the evaluation process failed on the evaluation of frame {snapshot.frames} "
                                       f"({reply['error']}) at frame {frames}; {resume_hint(self.last_checkpoint)}")
            layout = reply.get("layout")
            done.append((snapshot, EpisodeResults(**reply["episodes"], layout=None if layout is None else
                                                  map_from_dict(layout, name=str(layout.pop("name"))))))
            if self.pending:
                self._send(self.pending[0])
        return done

    def _ready(self, frames: int, *, wait: bool) -> bool:
        while True:
            if self._conn.poll(POLL_S if wait else 0):
                return True
            if not self.process.is_alive():
                raise self._failure(frames)
            if not wait:
                return False

    def _failure(self, frames: int) -> EvaluationFailed:
        self.process.join(timeout=1.0)
        what = f"the evaluation of frame {self.pending[0].frames}" if self.pending else "its next evaluation"
        return EvaluationFailed(f"the evaluation process (pid {self.process.pid}, exit code {self.process.exitcode}) "
                                f"ended before {what} was back, at frame {frames}; "
                                f"{resume_hint(self.last_checkpoint)}")

    def close(self) -> None:
        """End the process (evaluations still pending are dropped: a checkpoint holds them)."""
        if self.process.is_alive():
            # An empty message, not the pipe's end: a forked process holds a copy of this end too.
            with contextlib.suppress(OSError):
                self._conn.send_bytes(b"")
        self._conn.close()
        self.process.join(timeout=5.0)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join()


def serve(conn: Connection, cfg: TrainConfig) -> None:
    """The evaluation process: build the evaluation env and actor of ``cfg`` (as the trainer builds them), then
    for each set of actor weights received fly one evaluation and send its episodes back, until the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the trainer's: its graceful stop ends this process
    torch.set_num_threads(1)
    cfg = replace(cfg, env=replace(cfg.env, geodesic=replace(cfg.env.geodesic, background=False)))
    env = make_env(cfg, num_envs=episode_envs(cfg.eval.episodes), seed=cfg.seed + cfg.eval.seed_offset,
                   device=torch.device("cpu"))
    actor = build_actor(env, cfg.algo)
    policy = flight_policy(actor, env, shield=cfg.shield, drift=cfg.shield_drift)
    while True:
        try:
            message = conn.recv_bytes()
        except EOFError:  # the trainer has ended
            return
        if not message:  # the trainer's close()
            return
        job = torch.load(io.BytesIO(message), weights_only=True)
        try:
            actor.load_state_dict(job["actor"])
            results = evaluation_episodes(env, policy, seed=cfg.seed + cfg.eval.seed_offset, episodes=cfg.eval.episodes)
            reply: dict[str, Any] = {"episodes": {f.name: getattr(results, f.name) for f in fields(results)
                                                  if f.name != "layout"}}
            if results.layout is not None:  # plain containers through the pipe; a MapSpec again on the other side
                reply["layout"] = {**results.layout.to_dict(), "name": results.layout.name}
        except Exception as error:  # a bug, memory: the trainer stops with this line
            reply = {"error": f"{type(error).__name__}: {first_line(error)[:300]}"}
        conn.send_bytes(_to_bytes(reply))


def _to_bytes(value: Any) -> bytes:
    """``value`` (tensors and plain containers) as torch.save writes it: no file descriptors cross the pipe."""
    buffer = io.BytesIO()
    torch.save(value, buffer)
    return buffer.getvalue()
