"""Long apps keep what they finished: SIGTERM / Ctrl-C during ``uav_rl.distil`` and ``uav_rl.benchmark``, through
the real command lines (issue 37, item 4).

Each test starts the app in a subprocess (under a 4 GiB address-space cap), waits for a file the app writes at a
boundary of its work (never a fixed time), sends the signal, and checks the exit code (128 + the signal), the one
line that says what was kept and how to resume, the files kept, and that the resume ends with the files an
uninterrupted run writes.
"""

from __future__ import annotations

import json
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from tests.helpers import ROOT, untimed
from uav_rl import checkpoint as ckpt
from uav_rl.distil import RESUME_KEY

MEMORY_CAP = 4 * 2**30  # bytes of address space per app process
PATIENCE_S = 300  # a safety net only: a test that has not seen what it waits for by then fails saying what
# A distillation that would run for minutes: it is stopped long before, and resumed (and run straight) to a few.
DISTIL = ["steps=6", "num_envs=4", "eval_episodes=4", "progress=false"]
# Every held-out map flown twice: about a tenth of a second a map, so a signal after the first row lands mid-suite.
BENCHMARK = ["suite=heldout", "episodes=2", "planner_episodes=0"]


def _capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


def app(module: str, *args: str) -> subprocess.CompletedProcess[str]:
    """``python -m module args...`` to its end, capped; exit code and output."""
    return subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=PATIENCE_S, preexec_fn=_capped)


def stopped(module: str, args: list[str], ready: Callable[[], bool], signum: int, logs: Path) -> tuple[int, str]:
    """Start ``module``, wait until ``ready()`` (a file the app wrote at a boundary), send ``signum``; its exit code
    and stderr."""
    logs.mkdir(parents=True, exist_ok=True)
    with open(logs / "stdout", "w") as out, open(logs / "stderr", "w") as err:
        process = subprocess.Popen([sys.executable, "-m", module, *args], cwd=ROOT, stdout=out, stderr=err,
                                   preexec_fn=_capped)
        try:
            deadline = time.monotonic() + PATIENCE_S
            while not ready():
                assert process.poll() is None, f"{module} ended before the signal:\n{(logs / 'stderr').read_text()}"
                assert time.monotonic() < deadline, f"{module}: nothing to wait for in {PATIENCE_S} s"
                time.sleep(0.02)
            process.send_signal(signum)
            code = process.wait(timeout=PATIENCE_S)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
    return code, (logs / "stderr").read_text()


def the_stop_line(stderr: str, signum: int) -> str:
    """The one line the app ended with (after the first signal's notice), checked to be its only message."""
    lines = [line for line in stderr.replace("\r", "\n").splitlines() if line.strip()]
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-3000:]
    assert [line for line in lines if "stopped by signal" in line] == [lines[-1]], stderr[-3000:]
    notice = f"{signal.Signals(signum).name} received: finishing this "
    assert len([line for line in lines if line.startswith(notice)]) == 1, stderr[-3000:]  # (between progress bars)
    return lines[-1]


def json_iterations(path: Path) -> int:
    """How many entries distil.json lists (0 while it is not there)."""
    try:
        return len(json.loads(path.read_text())["iterations"])
    except (OSError, ValueError, KeyError):
        return 0


@pytest.mark.slow  # ~35 s of real app runs (CI runs it in make test-slow): the default suite stays under 10 min
def test_sigterm_during_distil_keeps_the_iterations_and_the_resume_ends_as_the_straight_run(tmp_path: Path) -> None:
    run = tmp_path / "stopped"
    # distil.json is rewritten at every iteration boundary: with two entries the first iteration is done.
    code, stderr = stopped("uav_rl.distil", [*DISTIL, "iterations=1000", f"hydra.run.dir={run}"],
                           lambda: json_iterations(run / "distil.json") >= 2, signal.SIGTERM, tmp_path / "logs")
    assert code == 128 + signal.SIGTERM, stderr[-3000:]
    kept = json.loads((run / "distil.json").read_text())
    done = len(kept["iterations"]) - 1
    last = run / "checkpoints" / "last.pt"
    assert the_stop_line(stderr, signal.SIGTERM) == (
        f"stopped by signal 15 after iteration {done} of 1000; kept {last} and {run / 'distil.json'}. "
        f"Resume with: python -m uav_rl.distil <the same overrides> resume={last}")
    assert kept["complete"] is False and done >= 1 and (run / "checkpoints" / "best.pt").is_file()
    assert not (run / "distil.png").exists()
    assert ckpt.load_checkpoint(last)[RESUME_KEY]["iterations_done"] == done
    assert ckpt.load_policy(last).evaluation == kept["iterations"][-1]  # last.pt reads as a policy

    # The resume (one iteration more than were done; it may lower the 1000) and the straight run of as many.
    total = f"iterations={done + 1}"
    resumed = app("uav_rl.distil", *DISTIL, total, f"resume={last}", f"hydra.run.dir={tmp_path / 'resumed'}")
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    straight = app("uav_rl.distil", *DISTIL, total, f"hydra.run.dir={tmp_path / 'straight'}")
    assert straight.returncode == 0, straight.stderr[-3000:]
    for name in ("best.pt", "last.pt"):
        a, b = (torch.load(tmp_path / d / "checkpoints" / name, weights_only=True) for d in ("resumed", "straight"))
        assert sorted(a) == sorted(b) and RESUME_KEY not in a, name
        for key, tensor in a["actor"].items():
            assert torch.equal(tensor, b["actor"][key]), (name, key)
        assert untimed({k: v for k, v in a.items() if k not in ("actor", "critic")}) == untimed(
            {k: v for k, v in b.items() if k not in ("actor", "critic")}), name
    summaries = [json.loads((tmp_path / d / "distil.json").read_text()) for d in ("resumed", "straight")]
    assert summaries[0].pop("resumed_from") == str(last)
    assert untimed(summaries[0]) == untimed(summaries[1]) and "complete" not in summaries[1]


def rows(path: Path) -> int:
    """Rows benchmark.json holds (0 while it is not there)."""
    try:
        return sum(len(entry["maps"]) for entry in json.loads(path.read_text())["checkpoints"])
    except (OSError, ValueError, KeyError):
        return 0


@pytest.mark.slow  # ~50 s of real app runs (CI runs it in make test-slow): the default suite stays under 10 min
def test_sigterm_during_benchmark_keeps_the_rows_and_the_same_command_continues(tmp_path: Path) -> None:
    run = tmp_path / "stopped"
    command = [*BENCHMARK, f"hydra.run.dir={run}"]
    code, stderr = stopped("uav_rl.benchmark", command, lambda: rows(run / "benchmark.json") >= 1, signal.SIGTERM,
                           tmp_path / "logs")
    assert code == 128 + signal.SIGTERM, stderr[-3000:]
    partial = json.loads((run / "benchmark.json").read_text())
    done = rows(run / "benchmark.json")
    assert partial["partial"] is True and 1 <= done < 24, done
    assert the_stop_line(stderr, signal.SIGTERM) == (
        f"stopped by signal 15 after {done} of 24 map flights; kept their rows in {run / 'benchmark.json'} "
        f"(partial). Resume with: python -m uav_rl.benchmark <the same overrides> hydra.run.dir={run}")
    assert partial["checkpoints"][0]["mean"]["maps"] == done  # the means of the rows there

    continued = app("uav_rl.benchmark", *command)
    assert continued.returncode == 0, continued.stderr[-3000:]
    straight = app("uav_rl.benchmark", *BENCHMARK, f"hydra.run.dir={tmp_path / 'straight'}")
    assert straight.returncode == 0, straight.stderr[-3000:]
    # The same file, byte for byte (the rows kept were read back and written again as they were).
    assert (run / "benchmark.json").read_text() == (tmp_path / "straight" / "benchmark.json").read_text()
    assert "partial" not in json.loads((run / "benchmark.json").read_text())
    assert (run / "benchmark.png").is_file() and not (run / "benchmark.partial.pt").exists()
    assert not (run / "failed.json").exists()  # the stop's record, gone once the run finished
    assert continued.stdout.replace(str(run), "<run>") == straight.stdout.replace(str(tmp_path / "straight"), "<run>")


def test_ctrl_c_during_benchmark_is_one_line(tmp_path: Path) -> None:
    run = tmp_path / "stopped"
    code, stderr = stopped("uav_rl.benchmark", [*BENCHMARK, f"hydra.run.dir={run}"],
                           lambda: rows(run / "benchmark.json") >= 1, signal.SIGINT, tmp_path / "logs")
    assert code == 128 + signal.SIGINT, stderr[-3000:]
    assert the_stop_line(stderr, signal.SIGINT).startswith("stopped by signal 2 after ")
    assert json.loads((run / "benchmark.json").read_text())["partial"] is True


@pytest.mark.slow
def test_ctrl_c_during_distil_is_one_line(tmp_path: Path) -> None:
    run = tmp_path / "stopped"
    code, stderr = stopped("uav_rl.distil", [*DISTIL, "iterations=1000", f"hydra.run.dir={run}"],
                           lambda: json_iterations(run / "distil.json") >= 1, signal.SIGINT, tmp_path / "logs")
    assert code == 128 + signal.SIGINT, stderr[-3000:]
    assert the_stop_line(stderr, signal.SIGINT).startswith("stopped by signal 2 after iteration ")
    assert (run / "checkpoints" / "last.pt").is_file()
