"""Graceful stop on SIGTERM / SIGINT: finish the batch, write a checkpoint, say how to resume.

The first signal only raises a flag that the training loop reads between batches, so the checkpoint is
taken at a batch boundary and a resumed run continues exactly as the uninterrupted one would. A second
signal restores the default handler and re-raises it: the process ends at once.
"""

from __future__ import annotations

import signal
import sys
from types import FrameType, TracebackType

SIGNALS = (signal.SIGTERM, signal.SIGINT)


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
