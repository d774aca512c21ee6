"""How a run ends early: a graceful stop on SIGTERM / SIGINT (finish the batch, write a checkpoint, say how to
resume), and :class:`RunFailed`, a failure whose message says all (the apps end it with one line, exit 1).

The first signal only raises a flag that the training loop reads between batches, so the checkpoint is
taken at a batch boundary and a resumed run continues exactly as the uninterrupted one would. A second
signal restores the default handler and re-raises it: the process ends at once.
"""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from types import FrameType, TracebackType

SIGNALS = (signal.SIGTERM, signal.SIGINT)


class RunFailed(RuntimeError):
    """A run that failed for a reason its message explains in full (a worker died, the compiler failed): the
    app prints it as one line and exits 1, recording it in the run dir."""


class Interrupted(Exception):
    """A run stopped by a signal after writing its checkpoint."""

    def __init__(self, signum: int, checkpoint: Path, frames: int) -> None:
        super().__init__(
            f"stopped by signal {signum} at {frames} frames; checkpoint written to {checkpoint}. Resume with:\n"
            f"  python -m uav_rl.train <the same overrides> checkpoint.resume={checkpoint}"
        )
        self.signum = signum


class GracefulStop:
    """Context manager; ``received`` is the signal number once one arrived (else ``None``)."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> GracefulStop:
        try:
            for signum in SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        except ValueError:  # not the main thread (e.g. a thread-based launcher): keep the defaults
            self._previous.clear()
        return self

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.received is not None:
            signal.signal(signum, signal.SIG_DFL)
            signal.raise_signal(signum)
            return
        self.received = signum
        print(f"\n{signal.Signals(signum).name} received: finishing this batch and writing a checkpoint "
              "(send it again to stop at once)", file=sys.stderr, flush=True)

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
