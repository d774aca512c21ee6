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
from uav_rl import checkpoint as ckpt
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


# A writer that saves ever-changing 8 MB checkpoints as fast as it can: SIGKILL lands mid-write.
WRITER = """
import sys, torch
from uav_rl.checkpoint import save_checkpoint
for i in range(10**6):
    save_checkpoint(sys.argv[1], {"i": i, "blob": torch.full((2_000_000,), float(i))})
    print(i, flush=True)
"""


def test_sigkill_during_a_checkpoint_write_never_leaves_a_corrupt_file(tmp_path: Path) -> None:
    path = tmp_path / "checkpoints" / "last.pt"
    for delay in (0.0, 0.011, 0.037):  # kills at different points of a write
        process = subprocess.Popen([sys.executable, "-c", WRITER, str(path)], cwd=ROOT, stdout=subprocess.PIPE,
                                   text=True)
        assert process.stdout is not None
        first = int(process.stdout.readline())  # one write has completed: last.pt exists
        time.sleep(delay)
        process.kill()
        process.wait(timeout=30)
        state = load_checkpoint(path)  # never truncated or half-written
        assert state["i"] >= first and torch.equal(state["blob"], torch.full((2_000_000,), float(state["i"])))
    # A kill mid-write leaves its temporary file beside last.pt; the next successful write clears it.
    (path.parent / ".last.pt.leftover.tmp").write_bytes(b"half a checkpoint")
    ckpt.save_checkpoint(path, {"i": -1})
    assert not list(path.parent.glob(".last.pt.*.tmp"))
    assert load_checkpoint(path)["i"] == -1


def test_second_signal_stops_at_once(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    checkpoint = run_dir / "checkpoints" / "last.pt"
    batches = [*LONG, "algo.frames_per_batch=8192", "env.num_envs=64", "algo.minibatch_size=256",
               "checkpoint.interval_frames=8192"]
    process = subprocess.Popen([sys.executable, "-m", "uav_rl.train", *batches, f"hydra.run.dir={run_dir}"],
                               cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert process.stderr is not None
    deadline = time.monotonic() + 120
    while not checkpoint.exists():  # one batch done: the loop (and its signal handlers) is running
        assert process.poll() is None and time.monotonic() < deadline, "training did not start"
        time.sleep(0.2)
    process.send_signal(signal.SIGTERM)
    lines = []
    for line in process.stderr:  # the first signal's message, then the second signal at once
        lines.append(line)
        if "SIGTERM received" in line:
            break
    assert any("SIGTERM received" in line for line in lines), "".join(lines)
    started = time.perf_counter()
    process.send_signal(signal.SIGTERM)
    rest = process.communicate(timeout=30)[1]
    assert process.returncode == -signal.SIGTERM, rest  # ended by the signal itself, not the graceful path
    assert time.perf_counter() - started < 10
    assert "checkpoint.resume=" not in rest
    assert load_checkpoint(checkpoint)["frames"] % 8192 == 0  # whatever was on disk is still whole
