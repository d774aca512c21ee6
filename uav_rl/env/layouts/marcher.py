"""Geodesic fields marched in a background process while the trainer steps and learns."""

from __future__ import annotations

import multiprocessing
import multiprocessing.util
import signal
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import torch

from uav_rl.env.config import GeodesicConfig
from uav_rl.env.fields import geodesic_field

FieldJob = Future[tuple[np.ndarray, np.ndarray]]
"""A background field job: the (distance, origin) arrays of some pool rows."""
FIELD_CHUNK = 16
"""Layouts per background field job: the first chunks of a fresh pool are back before the resets reach them."""


class FieldMarcher:
    """One background process that marches geodesic fields while the trainer steps and learns.

    scikit-fmm holds the GIL, so a thread would not overlap it; a process on the other core does. Shared by every
    :class:`RandomPool` of the process (forked on first use, as a DataLoader worker is; one torch thread). The
    fields it returns are computed by the same :func:`geodesic_field` on the CPU as the synchronous path, so a
    run's numbers do not depend on whether (or when) it was used. Not used where ``fork`` is not available
    (spawn would re-run the user's script) or inside a daemonic process (a multi_sync worker may not have
    children), and given up, for synchronous marching, if its process dies.

    The process is stopped when this one exits, however it exits: a worker process of multiprocessing (joblib's
    loky workers, which run Hydra's joblib launcher) ends through multiprocessing's exit function, which joins its
    non-daemonic children before the interpreter's own exit hooks (where ``concurrent.futures`` would stop the
    pool) run, so without :meth:`shutdown` registered as its finaliser that join would wait forever.
    """

    _executor: ProcessPoolExecutor | None = None
    _broken = False

    @classmethod
    def available(cls) -> bool:
        return (not cls._broken and not multiprocessing.current_process().daemon
                and "fork" in multiprocessing.get_all_start_methods())

    @classmethod
    def submit(cls, circles: torch.Tensor, rectangles: torch.Tensor, goal: torch.Tensor, goal_radius: torch.Tensor,
               bounds: torch.Tensor, config: GeodesicConfig,
               window: tuple[torch.Tensor, float] | None) -> FieldJob | None:
        """Queue one field job (None if the process has died: march here instead)."""
        if cls._executor is None:
            cls._executor = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("fork"),
                                                initializer=_start_marcher)
            multiprocessing.util.Finalize(None, cls.shutdown, exitpriority=100)
        c, r, g, gr, b = (t.detach().cpu().numpy() for t in (circles, rectangles, goal, goal_radius, bounds))
        centres = None if window is None else (window[0].detach().cpu().numpy(), window[1])
        try:
            return cls._executor.submit(_march, c, r, g, gr, b, config, centres)
        except BrokenProcessPool:
            cls._broken, cls._executor = True, None
            return None

    @classmethod
    def shutdown(cls) -> None:
        """Stop the process (jobs still queued are dropped); a later :meth:`submit` starts a new one."""
        executor, cls._executor = cls._executor, None
        if executor is not None:
            executor.shutdown(wait=True, cancel_futures=True)

    @classmethod
    def result(cls, future: FieldJob) -> tuple[np.ndarray, np.ndarray] | None:
        """The future's (distance, origin), or None if the process died (marching goes synchronous)."""
        try:
            return future.result()
        except BrokenProcessPool:
            cls._broken, cls._executor = True, None
            return None


def _start_marcher() -> None:
    """The background process's set-up: one torch thread, and the default signal dispositions, not the trainer's
    (forked mid-run, it would inherit the graceful-stop handler and ignore SIGTERM). Ctrl-C is the trainer's to
    handle: the process stops when the trainer exits."""
    torch.set_num_threads(1)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _march(circles: np.ndarray, rectangles: np.ndarray, goal: np.ndarray, goal_radius: np.ndarray,
           bounds: np.ndarray, config: GeodesicConfig,
           window: tuple[np.ndarray, float] | None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`geodesic_field` of numpy inputs on the CPU, as numpy (the background process's job)."""
    c, r, g, gr, b = (torch.from_numpy(a) for a in (circles, rectangles, goal, goal_radius, bounds))
    field = geodesic_field(c, r, g, gr, b, config,
                           window=None if window is None else (torch.from_numpy(window[0]), window[1]))
    return field.distance.numpy(), field.origin.numpy()
