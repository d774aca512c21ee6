"""Atomic PNG writes at one resolution: every figure of the package is saved through :func:`save_png`."""

from __future__ import annotations

import os
import uuid
from pathlib import Path

from matplotlib.figure import Figure

SAVE_DPI = 150
"""Resolution of saved PNGs, dots per inch."""


def save_png(figure: Figure, path: str | Path) -> None:
    """Write ``figure`` to ``path`` as PNG atomically: a temporary file in the same folder, then a rename."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Not mkstemp: its 0600 mode would survive the rename; savefig creates the file with the umask's mode.
    temporary = target.with_name(f".{target.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        figure.savefig(temporary, format="png", dpi=SAVE_DPI, bbox_inches="tight")
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
