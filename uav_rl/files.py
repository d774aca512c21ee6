"""Files a kill never leaves half written, where the shipped policies lie, and the errors of reading and writing them.

Pure Python (no torch): the apps' start-up (:mod:`uav_rl.cli`) and a flight through the exported policy
(``python -m uav_rl.fly``) use them before, or without, importing torch. :mod:`uav_rl.checkpoint` owns what the
files hold and re-exports these.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
"""The shipped policies, each ``<name>.pt``: ``checkpoint=<name>`` names one (``generalist``, ``generalist_charge``,
``generalist_shielded``, ``generalist_distilled``)."""
PRETRAINED = PRETRAINED_DIR / "generalist_distilled.pt"
"""The default shipped policy, the shield-trained generalist with the refiner distilled into it (``uav_rl.distil``;
flown inside the lookahead shield, as it was trained): evaluate, benchmark and fly use it when no checkpoint is
given."""


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read: missing, truncated or not ours."""


class WriteError(OSError):
    """A file that could not be written (a full disk, a dir that cannot be written); ``path`` names it, and the file
    that was there before is untouched."""

    def __init__(self, path: Path, error: OSError) -> None:
        reason = error.strerror or str(error) or type(error).__name__
        code = f" [errno {error.errno}]" if error.errno is not None else ""
        super().__init__(error.errno, f"cannot write {path}: {reason}{code}")
        self.path = path

    def __str__(self) -> str:
        return str(self.strerror)


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


FILE_MODE = 0o666
"""The mode a new file asks for before the umask (as ``open(path, "w")`` does)."""


@functools.cache
def _umask() -> int:
    """The process's umask, read once (by setting it and setting it back: there is no other portable way, and doing
    it on every write would race with other threads creating files)."""
    mask = os.umask(0o077)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | Path, write: Any) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, fsync it, then rename it onto ``path``.

    Raises:
        WriteError: the file could not be written (``path`` keeps what it held before).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as error:
        raise WriteError(path, error) from error
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            # mkstemp makes the file 0600; a file written in place would get the umask's mode (0644 by default),
            # which other users of a shared machine (and a cluster's other jobs) expect of a run's outputs.
            os.fchmod(handle.fileno(), FILE_MODE & ~_umask())
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        Path(tmp).unlink(missing_ok=True)
        # torch.save reports a failed write as a RuntimeError whose context is the OSError.
        os_error = error if isinstance(error, OSError) else error.__context__ if isinstance(error, RuntimeError) else None
        if isinstance(os_error, OSError) and not isinstance(os_error, WriteError):
            raise WriteError(path, os_error) from error
        raise
    # A process killed mid-write (SIGKILL, power loss) leaves its temporary file behind, never a broken
    # ``path``; the next successful write clears those leftovers (best effort: never fails the write).
    leftover = re.compile(rf"\.{re.escape(path.name)}\.[a-z0-9_]{{8}}\.tmp")  # mkstemp's names for this path
    for stale in path.parent.iterdir():
        if leftover.fullmatch(stale.name):
            with contextlib.suppress(OSError):
                stale.unlink(missing_ok=True)


def write_json(path: str | Path, data: dict[str, Any]) -> None:
    """Atomically write ``data`` as indented JSON."""
    atomic_write_bytes(path, lambda f: f.write((json.dumps(data, indent=2) + "\n").encode()))


def resolve_checkpoint(path: str | Path | None, *, prefer: tuple[str, ...] = ("best.pt", "last.pt")) -> Path:
    """A checkpoint file; for a run dir the first of ``prefer`` in its ``checkpoints/`` (a policy: best.pt,
    else last.pt; a resume passes ``("last.pt",)``); None: the shipped generalist; the bare name of a shipped
    policy (``generalist_charge``) that is not a path here: its file in ``uav_rl/pretrained``."""
    if path is None or str(path) in ("", "None", "null"):
        if not PRETRAINED.is_file():
            raise CheckpointError(f"checkpoint=null: no checkpoint given and the shipped generalist {PRETRAINED} "
                                  "is missing; pass checkpoint=PATH")
        return PRETRAINED
    shipped = PRETRAINED_DIR / f"{path}.pt"
    if not Path(path).exists() and Path(str(path)).name == str(path) and shipped.is_file():
        return shipped
    path = Path(path)
    if path.is_dir():
        for name in prefer:
            if (path / "checkpoints" / name).is_file():
                return path / "checkpoints" / name
        raise CheckpointError(f"checkpoint={str(path)!r}: a directory without checkpoints/{' or '.join(prefer)}")
    return path
