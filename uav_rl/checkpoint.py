"""Atomic checkpoint files: written to a temporary name, then renamed, so a kill never leaves half a file."""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import re
import tempfile
from pathlib import Path
from typing import Any

import torch

FORMAT = "uav-rl-checkpoint-v1"
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"
"""The shipped policies, each ``<name>.pt``: ``checkpoint=<name>`` names one (``generalist``, ``generalist_charge``,
``generalist_shielded``, ``generalist_distilled``)."""
PRETRAINED = PRETRAINED_DIR / "generalist_distilled.pt"
"""The default shipped policy, the shield-trained generalist with the refiner distilled into it (``uav_rl.distil``;
flown inside the lookahead shield, as it was trained): evaluate, benchmark and fly use it when no checkpoint is
given."""


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read: missing, truncated or not ours."""


def atomic_write_bytes(path: str | Path, write: Any) -> None:
    """Call ``write(file)`` on a temporary file beside ``path``, fsync it, then rename it onto ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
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


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> None:
    """Atomically save ``state`` tagged with our format name.

    ``state`` must hold only tensors and plain containers (dict, list, tuple, str, numbers, None): what
    :func:`load_checkpoint` reads back with ``weights_only=True`` (convert a TensorDict with ``to_dict()``).
    """
    atomic_write_bytes(path, lambda f: torch.save({"format": FORMAT, **state}, f))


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


def load_checkpoint(path: str | Path | None) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint` (a run dir: its best, else its last).

    Loaded with ``weights_only=True``: a file whose pickle names anything but tensors and plain containers is
    refused before any of it runs.

    Raises:
        CheckpointError: the file is missing, truncated, not written by uav-rl, or needs more than tensors.
    """
    path = resolve_checkpoint(path)
    if not path.is_file():
        shipped = ", ".join(sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt")))
        raise CheckpointError(f"checkpoint={str(path)!r}: file not found (shipped policies, by name: {shipped})")
    try:
        # weights_only: tensors and plain containers only, so loading a shared checkpoint never runs code
        # (a pickle can name any callable; torch's restricted unpickler refuses them).
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        # torch's restricted unpickler names the callable it refused ("... unsupported GLOBAL ..."); any other
        # failure of the unpickler is a broken or foreign file.
        if "global" not in str(error).lower():
            raise CheckpointError(f"checkpoint={str(path)!r}: not a readable checkpoint (UnpicklingError)") from None
        raise CheckpointError(
            f"checkpoint={str(path)!r}: refused: it holds objects other than tensors and plain containers, and "
            "loading those could run code (uav-rl checkpoints never do)"
        ) from None
    except Exception as error:  # torch raises several types for truncated or foreign files
        raise CheckpointError(f"checkpoint={str(path)!r}: not a readable checkpoint ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint={str(path)!r}: not a uav-rl checkpoint (format {FORMAT} expected)")
    return state
