"""How a run ends early: a graceful stop on SIGTERM / SIGINT (finish the unit of work under way, write what a
resume needs, say how to resume), and :class:`RunFailed`, a failure whose message says all (the apps end it with
one line, exit 1).

The first signal only raises a flag that the app's loop reads between units of work (a training batch, a
distillation iteration, a benchmark's map), so what is written is taken at such a boundary and a resumed run
continues exactly as the uninterrupted one would; Ctrl-C is the same flag, never a KeyboardInterrupt traceback. A
second signal restores the default handler and re-raises it: the process ends at once.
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


def resume_hint(last: Path) -> str:
    """What a failed run's one line says of its last checkpoint ``last`` (the run's last.pt): how to resume from it,
    or that none was written yet."""
    if last.is_file():
        return f"the last checkpoint {last} is intact: resume with checkpoint.resume={last}"
    return "no checkpoint was written yet"


class Interrupted(Exception):
    """A run stopped by a signal after writing what it had finished; the message says what and how to resume.

    ``Interrupted(signum, checkpoint, frames)`` is training's (``checkpoint.resume=`` on the next line); another
    app names itself, where it stopped, what it kept and its resume override, and gets one line::

        Interrupted(15, app="uav_rl.distil", stopped="after iteration 2 of 10",
                    kept="RUN/checkpoints/last.pt and RUN/distil.json", resume="resume=RUN/checkpoints/last.pt")
    """

    def __init__(self, signum: int, checkpoint: Path | None = None, frames: int | None = None, *,
                 app: str = "uav_rl.train", stopped: str | None = None, kept: str | None = None,
                 resume: str | None = None) -> None:
        if resume is None:  # training's message, two lines
            text = (f"stopped by signal {signum} at {frames} frames; checkpoint written to {checkpoint}. Resume with:\n"
                    f"  python -m uav_rl.train <the same overrides> checkpoint.resume={checkpoint}")
        else:
            text = (f"stopped by signal {signum} {stopped}; kept {kept}. Resume with: "
                    f"python -m {app} <the same overrides> {resume}")
        super().__init__(text)
        self.signum = signum


class GracefulStop:
    """Context manager; ``received`` is the signal number once one arrived (else ``None``).

    ``finishing``: what the first signal's notice says the run does before it stops.
    """

    def __init__(self, finishing: str = "this batch and writing a checkpoint") -> None:
        self.finishing = finishing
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
        print(f"\n{signal.Signals(signum).name} received: finishing {self.finishing} "
              "(send it again to stop at once)", file=sys.stderr, flush=True)

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
