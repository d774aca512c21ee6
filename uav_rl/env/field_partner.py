"""A second process that marches a share of the geodesic fields a step needs at once (a sensed map's, marched again
whenever a newly known cell blocks the way; ``uav_rl.env.known_fields``).

A full map's fields are marched ahead, in :class:`~uav_rl.env.layouts.FieldMarcher`'s process on the other core; a
sensed map's are needed within the step that made them stale, so that core sits idle while this one marches. The
partner takes the last share of them: this process writes what it needs down a pipe (each grid's origin, the goal,
the masks as one byte a cell: a few kB a field), marches the first share, and reads the partner's distances back.
scikit-fmm holds the GIL, so a thread would not overlap it; and the pipe is this thread's own (no executor's
thread, which would take the GIL in turn for every job). The partner computes the same :func:`goal_level` and
:func:`travel_times` on the CPU, so the fields are the same, to the bit, whether it marched them or not.

Used with ``env.geodesic.background`` (the default), not where ``fork`` is not available nor inside a daemonic process
(the env and evaluation processes of ``collector=async`` and ``eval.background``, which march their own fields as
they do a random map's), and given up, for marching here, if its process dies. It ignores SIGINT (Ctrl-C is the
trainer's), takes the default SIGTERM, and is daemonic: multiprocessing ends it when this process exits.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import os
import signal
from multiprocessing.process import BaseProcess

import numpy as np
import torch

from uav_rl.env.config import GeodesicConfig
from uav_rl.env.fields import goal_level, grid_at, travel_times


class FieldPartner:
    """The partner process of this one (started on first use, shared by every env of the process)."""

    _process: BaseProcess | None = None
    _connection: multiprocessing.connection.Connection | None = None
    _owner: int | None = None  # the pid that started it (a process forked from that one starts its own)
    _broken = False

    @classmethod
    def available(cls) -> bool:
        return (not cls._broken and not multiprocessing.current_process().daemon
                and "fork" in multiprocessing.get_all_start_methods())

    @classmethod
    def send(cls, origin: torch.Tensor, goal: torch.Tensor, goal_radius: torch.Tensor, codes: torch.Tensor,
             config: GeodesicConfig) -> bool:
        """Ask for the distances of fields on grids from ``origin [B, 2]`` to ``goal [B, 2]`` (``goal_radius
        [1, 1]``) whose cells ``codes [B, NX, NY]`` are blocked (bit 0) or slow (bit 1); False if the partner is
        gone (march them here). Each call is answered by one :meth:`receive`, in order."""
        try:
            if cls._connection is None or cls._owner != os.getpid():
                cls._start()
            assert cls._connection is not None
            cls._connection.send((*(t.detach().cpu().numpy() for t in (origin, goal, goal_radius, codes)), config))
        except OSError:
            cls._give_up()
            return False
        return True

    @classmethod
    def receive(cls) -> np.ndarray | None:
        """The distances ``[B, NX, NY]`` (float32) the last :meth:`send` asked for; None if the partner died."""
        try:
            assert cls._connection is not None
            answer = cls._connection.recv()
        except (OSError, EOFError):
            cls._give_up()
            return None
        if isinstance(answer, BaseException):
            raise answer
        distances: np.ndarray = answer
        return distances

    @classmethod
    def _start(cls) -> None:
        here, there = multiprocessing.get_context("fork").Pipe()
        process = multiprocessing.get_context("fork").Process(target=_serve, args=(there,), daemon=True,
                                                             name="uav_rl-field-partner")
        process.start()
        there.close()
        cls._process, cls._connection, cls._owner = process, here, os.getpid()

    @classmethod
    def _give_up(cls) -> None:
        cls._broken = True
        if cls._process is not None and cls._owner == os.getpid() and cls._process.is_alive():
            cls._process.terminate()
        cls._process, cls._connection, cls._owner = None, None, None


def known_times(origin: np.ndarray, goal: np.ndarray, goal_radius: np.ndarray, codes: np.ndarray,
                config: GeodesicConfig) -> np.ndarray:
    """What :meth:`FieldPartner.send` asks for, marched in this process."""
    grid = grid_at(torch.from_numpy(origin), codes.shape[1:], config.resolution)
    level = goal_level(grid, torch.from_numpy(goal), torch.from_numpy(goal_radius))
    cells = torch.from_numpy(codes)
    return travel_times(level, (cells & 1).bool(), (cells & 2).bool(), config).numpy()


def _serve(connection: multiprocessing.connection.Connection) -> None:
    """The partner's loop: one torch thread, the default SIGTERM, no SIGINT; until the pipe closes."""
    torch.set_num_threads(1)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):
            return
        try:
            answer: object = known_times(*job)
        except Exception as error:
            answer = error
        connection.send(answer)
