"""SIGTERM during training: checkpoint at the batch boundary, a resume message, and an exact resume."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

from tests.test_train import ROOT, TINY, make_config
from uav_rl.checkpoint import load_checkpoint
from uav_rl.train import train

LONG = [*TINY, "eval.interval_frames=256", "checkpoint.interval_frames=100000000", "total_frames=100000000"]


def test_sigterm_checkpoints_and_resume_matches_uninterrupted(tmp_path: Path) -> None:
    run_dir = tmp_path / "interrupted"
    process = subprocess.Popen([sys.executable, "-m", "uav_rl.train", *LONG, f"hydra.run.dir={run_dir}"],
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Let it train for a while (start-up takes a few seconds), then stop it.
    time.sleep(12)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert "checkpoint.resume=" in stderr and "Traceback" not in stderr
    assert not (run_dir / "summary.json").exists()
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    frames = state["frames"]
    assert frames > 0 and frames % 256 == 0

    end = frames + 512
    resumed = train(make_config(*LONG, f"total_frames={end}",
                                f"checkpoint.resume={run_dir / 'checkpoints' / 'last.pt'}"), tmp_path / "resumed")
    uninterrupted = train(make_config(*LONG, f"total_frames={end}"), tmp_path / "straight")
    for key in ("frames", "success_rate", "average_reward", "collision_rate", "path_length", "frames_to_target"):
        assert resumed[key] == uninterrupted[key], key
    weights = [torch.load(tmp_path / name / "checkpoints" / "last.pt", weights_only=False)["actor"]
               for name in ("resumed", "straight")]
    for name, tensor in weights[0].items():
        assert torch.equal(tensor, weights[1][name]), name
    history = json.loads((tmp_path / "resumed" / "evaluations.json").read_text())["evaluations"]
    assert [h["frames"] for h in history] == list(range(256, end + 1, 256))
