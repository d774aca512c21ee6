"""SIGTERM during training: checkpoint at the batch boundary, a resume message, and an exact resume."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import torch

from tests.helpers import ROOT, TINY, make_config
from uav_rl import checkpoint as ckpt
from uav_rl.checkpoint import load_checkpoint
from uav_rl.train import train

LONG = [*TINY, "eval.interval_frames=256", "checkpoint.interval_frames=100000000", "total_frames=100000000"]
# A safety net only: a test that has not seen what it waits for by then fails with a message saying what.
PATIENCE_S = 300
FIRST_SIGNAL = "SIGTERM received: finishing this batch and writing a checkpoint"


class Child:
    """``python -m uav_rl.train ... logger=csv`` in a subprocess, its stderr read line by line on a thread."""

    def __init__(self, overrides: list[str], run_dir: Path) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "uav_rl.train", *overrides, "logger=csv", f"hydra.run.dir={run_dir}"],
            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._queue: queue.Queue[str | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stderr is not None
        for line in self.process.stderr:
            self._queue.put(line)
        self._queue.put(None)  # end of stderr

    def wait_for(self, condition: Callable[[], bool], what: str) -> None:
        """Block until ``condition()`` holds (polling the run dir, not waiting a fixed time)."""
        deadline = time.monotonic() + PATIENCE_S
        while not condition():
            assert self.process.poll() is None, f"training ended before {what}:\n{self.stderr()}"
            assert time.monotonic() < deadline, f"no {what} in {PATIENCE_S} s:\n{self.stderr()}"
            time.sleep(0.1)

    def wait_for_line(self, wanted: Callable[[str], bool], what: str) -> str:
        deadline = time.monotonic() + PATIENCE_S
        while True:
            try:
                line = self._queue.get(timeout=max(deadline - time.monotonic(), 0.0))
            except queue.Empty:
                raise AssertionError(f"no {what} on stderr in {PATIENCE_S} s:\n{self.stderr()}") from None
            if line is None:
                raise AssertionError(f"stderr ended without {what}:\n{self.stderr()}")
            self.lines.append(line)
            if wanted(line):
                return line

    def finish(self) -> str:
        """Wait for the process to end; all of its stderr."""
        self.process.wait(timeout=PATIENCE_S)
        self._reader.join(timeout=PATIENCE_S)
        return self.stderr()

    def stderr(self) -> str:
        """What stderr has said so far (everything, once :meth:`finish` returned)."""
        while not self._queue.empty():
            line = self._queue.get_nowait()
            if line is not None:
                self.lines.append(line)
        return "".join(self.lines)

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def test_sigterm_checkpoints_and_resume_matches_uninterrupted(tmp_path: Path) -> None:
    run_dir = tmp_path / "interrupted"
    child = Child(LONG, run_dir)
    try:
        # The csv logger's files appear once the first batch is logged: the loop and its signal handlers
        # are running (a signal before that would take Python's default action and end the process).
        child.wait_for(lambda: any((run_dir / "logs").rglob("*.csv")), "a logged batch")
        child.process.send_signal(signal.SIGTERM)
        stderr = child.finish()
    finally:
        child.kill()
    assert child.process.returncode == 128 + signal.SIGTERM, stderr[-2000:]
    assert FIRST_SIGNAL in stderr and "Traceback" not in stderr, stderr[-2000:]
    assert not (run_dir / "summary.json").exists()
    checkpoint = run_dir / "checkpoints" / "last.pt"
    state = load_checkpoint(checkpoint)
    frames = state["frames"]
    assert frames > 0 and frames % 256 == 0
    # The message names the signal, the batch boundary it stopped at and the command that resumes.
    assert f"stopped by signal {int(signal.SIGTERM)} at {frames} frames; checkpoint written to {checkpoint}" in stderr
    assert f"checkpoint.resume={checkpoint}" in stderr

    end = frames + 512
    resumed = train(make_config(*LONG, f"total_frames={end}",
                                f"checkpoint.resume={run_dir / 'checkpoints' / 'last.pt'}"), tmp_path / "resumed")
    uninterrupted = train(make_config(*LONG, f"total_frames={end}"), tmp_path / "straight")
    for key in ("frames", "success_rate", "average_reward", "collision_rate", "path_length", "frames_to_target"):
        assert resumed[key] == uninterrupted[key], key
    weights = [torch.load(tmp_path / name / "checkpoints" / "last.pt", weights_only=True)["actor"]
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
    # Big batches, a periodic checkpoint after each: the signals land while the second batch is collected.
    batches = [*LONG, "algo.frames_per_batch=8192", "env.num_envs=64", "algo.minibatch_size=256",
               "checkpoint.interval_frames=8192"]
    child = Child(batches, run_dir)
    try:
        child.wait_for(checkpoint.exists, "the first batch's checkpoint")  # written just before batch 2 starts
        child.process.send_signal(signal.SIGTERM)
        child.wait_for_line(lambda line: FIRST_SIGNAL in line, "first-signal message")
        child.process.send_signal(signal.SIGTERM)
        rest = child.finish()
    finally:
        child.kill()
    assert child.process.returncode == -signal.SIGTERM, rest  # ended by the signal itself, not the graceful path
    assert "stopped by signal" not in rest and "checkpoint.resume=" not in rest, rest
    # Only the first batch's checkpoint is on disk: the graceful stop would have written one at 16384 frames.
    assert load_checkpoint(checkpoint)["frames"] == 8192
    assert not (run_dir / "summary.json").exists()
