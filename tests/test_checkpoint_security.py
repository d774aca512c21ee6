"""Checkpoints are shared: loading one never runs code (weights_only), and what we write loads that way."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from tests.helpers import ROOT, TINY, make_config
from uav_rl.checkpoint import FORMAT, CheckpointError, load_checkpoint
from uav_rl.train import train


class _Payload:
    """Unpickling this calls os.system: a file appears if the loader runs what the pickle names."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def evil_checkpoint(tmp_path: Path) -> tuple[Path, Path]:
    marker, path = tmp_path / "pwned", tmp_path / "evil.pt"
    torch.save({"format": FORMAT, "config": {}, "actor": _Payload(marker)}, path)
    return path, marker


def test_a_crafted_checkpoint_is_refused_and_runs_nothing(tmp_path: Path) -> None:
    path, marker = evil_checkpoint(tmp_path)
    with pytest.raises(CheckpointError, match=r"refused: it holds objects other than tensors and plain containers"):
        load_checkpoint(path)
    assert not marker.exists()


def test_evaluate_refuses_it_with_one_line_and_exit_2(tmp_path: Path) -> None:
    path, marker = evil_checkpoint(tmp_path)
    result = subprocess.run(
        [sys.executable, "-m", "uav_rl.evaluate", f"checkpoint={path}", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"error: checkpoint={str(path)!r}: refused: it holds objects other than tensors and plain containers, "
        "and loading those could run code (uav-rl checkpoints never do)"
    ]
    assert not marker.exists() and not (tmp_path / "run").exists()


def test_our_checkpoints_load_with_weights_only(tmp_path: Path) -> None:
    train(make_config(*TINY, "total_frames=256", "env=random"), tmp_path)  # random maps: the pool is saved too
    state = torch.load(tmp_path / "checkpoints/last.pt", weights_only=True)
    assert state["format"] == FORMAT and isinstance(state["carrier"], dict)
    assert load_checkpoint(tmp_path / "checkpoints/last.pt")["frames"] == 256
