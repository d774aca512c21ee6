"""Hostile input and faults through the real command lines (issue 37): one ``error:`` line, the exit code, never a
traceback, under the memory cap the CI machine can afford.

Each cause is one case. The cases run in a few child processes (``python -c DRIVER``, capped with RLIMIT_AS), each
calling the apps' ``main`` entry points one after another with the case's ``sys.argv``, as ``python -m uav_rl.APP``
would (an app's start costs seconds of imports: paid once per child, not per case); a fault (a full disk, a bug, a
Ctrl-C) is patched in for its case only. The causes that live outside an app's entry point (the run dir Hydra
makes, a real SIGINT) run as their own ``python -m``.
"""

from __future__ import annotations

import json
import re
import resource
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
import torch
import yaml
from tensordict.nn import TensorDictModule

from tests.helpers import TINY
from uav_rl.env import UAVEnv
from uav_rl.evaluation import run_episodes
from uav_rl.flight import EPISODE_BATCH, episode_envs

MEMORY_CAP = 4 * 2**30
"""Address space of each child (RLIMIT_AS): what the CI machine affords a test."""
ERROR_LINE = re.compile(r"error: \S")


def capped() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))


# The child: runs each case of the JSON file argv[1], writes the results to argv[2].
DRIVER = textwrap.dedent('''
    import contextlib, errno, importlib, io, json, os, signal, sys, traceback
    from unittest import mock

    def fault(name):
        if name and name.startswith("full_disk"):  # every file written (after the first N) fails as on a full disk
            real, calls, spared = os.fsync, [], int(name.rpartition("_")[2]) if name[-1].isdigit() else 0
            def fsync(fd):
                calls.append(fd)
                if len(calls) > spared:
                    raise OSError(errno.ENOSPC, "No space left on device")
                return real(fd)
            return mock.patch("uav_rl.files.os.fsync", fsync)
        if name == "bug":
            return mock.patch("uav_rl.fly.visibility_lower_bound", side_effect=RuntimeError("boom"))
        if name == "bug_in_a_sweep":
            return mock.patch("uav_rl.train.train", side_effect=ZeroDivisionError("in every job"))
        if name == "plot_denied":
            denied = PermissionError(errno.EACCES, "Permission denied")
            return mock.patch("uav_rl.plotting.plot_curves", side_effect=denied)
        if name == "ctrl_c_composing":
            return mock.patch("hydra._internal.hydra.Hydra.compose_config", side_effect=KeyboardInterrupt)
        if name == "ctrl_c_starting":  # a real SIGINT, while the app reads its map
            return mock.patch("uav_rl.fly.load_map", side_effect=lambda *a: os.kill(os.getpid(), signal.SIGINT))
        return contextlib.nullcontext()

    given, taken = sys.argv[1:3]  # (each case sets sys.argv)
    cases = json.load(open(given))
    results = {}
    for case in cases:
        module = importlib.import_module("uav_rl." + case["app"])
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), fault(case.get("fault")):
            try:
                if case["app"] == "compare":
                    code = module.main(case["argv"])
                else:
                    sys.argv = ["uav_rl." + case["app"], *case["argv"]]
                    module.main()
                    code = 0
            except SystemExit as exit_:
                code = exit_.code if isinstance(exit_.code, int) else 0 if exit_.code is None else 1
            except BaseException:
                traceback.print_exc()
                code = "escaped"
        results[case["name"]] = {"code": code, "stderr": err.getvalue(), "stdout": out.getvalue()}
    json.dump(results, open(taken, "w"))
''')


def run_children(groups: dict[str, list[dict[str, Any]]], workdir: Path) -> dict[str, dict[str, Any]]:
    """Run each group of cases in one capped child; every case's exit code and output."""
    results: dict[str, dict[str, Any]] = {}
    for group, cases in groups.items():
        given, taken = workdir / f"{group}-cases.json", workdir / f"{group}-results.json"
        given.write_text(json.dumps(cases))
        done = subprocess.run([sys.executable, "-c", DRIVER, str(given), str(taken)], cwd=workdir, capture_output=True,
                              text=True, timeout=600, preexec_fn=capped)
        assert done.returncode == 0 and taken.is_file(), done.stderr[-3000:]
        results.update(json.loads(taken.read_text()))
    return results


def case(name: str, app: str, *argv: str, code: int = 2, says: str, fault: str | None = None,
         group: str = "refused") -> dict[str, Any]:
    """One cause: its command line, the exit code and a piece of the one error line it must end with."""
    return {"name": name, "app": app, "argv": list(argv), "expect": code, "says": says, "fault": fault,
            "group": group}


TRAIN = ["logger=none", "progress=false"]
CUDA = torch.cuda.is_available()

CASES = [
    # A +key the schema does not know, in every app (it used to be ignored), and Hydra's own unknown key.
    case("plus-key-train", "train", *TRAIN, "+algo.lr=nan", says="algo.lr: not a field of algo (did you mean "
         "algo.lr_actor or algo.lr_critic"),
    case("unknown-key-train", "train", *TRAIN, "algo.lr=nan", says="algo.lr: not a field of algo (did you mean"),
    case("plus-key-top", "train", *TRAIN, "+foo=1", says="foo: not a field of the config (its fields: algo,"),
    case("plus-key-nested", "train", *TRAIN, "+env.reward.bonus=1", says="env.reward.bonus: not a field of env.reward"),
    case("plus-key-evaluate", "evaluate", "+eval.episode=3", says="eval.episode: not a field of eval (did you mean "
         "eval.episodes"),
    case("plus-key-fly", "fly", "map=simple", "+headng=1", says="headng: not a field of the config (did you mean "
         "heading"),
    case("plus-key-plan", "plan", "env=simple", "env.initial_heading=0.7", "+planner.max_expansion=9",
         says="planner.max_expansion: not a field of planner (did you mean planner.max_expansions"),
    case("plus-key-benchmark", "benchmark", "+episdes=3", says="episdes: not a field of the config (did you mean "
         "episodes"),
    case("plus-key-distil", "distil", "+lr_actor=1", says="lr_actor: not a field of the config (did you mean lr"),
    # Numbers: finite and in range, every field (NaN passes `<= 0`; a seed beyond 64 bits failed inside torch).
    case("seed-beyond-64-bits", "train", *TRAIN, "seed=18446744073709551616",
         says="seed=18446744073709551616: must be an integer in [0, 2**63 - 1]"),
    case("seed-negative-fly", "fly", "map=simple", "seed=-1", says="seed=-1: must be an integer in [0, 2**63 - 1]"),
    case("seed-offset", "train", *TRAIN, "eval.seed_offset=-1", says="eval.seed_offset=-1: must be an integer in"),
    case("num-threads-0", "plan", "env=simple", "env.initial_heading=0.7", "num_threads=0",
         says="num_threads=0: must be an integer >= 1"),
    case("num-threads-huge", "evaluate", "num_threads=100000", says="num_threads=100000: must be an integer in [1, "),
    case("entropy-nan", "train", *TRAIN, "algo.entropy_coeff=nan", says="algo.entropy_coeff=nan: must be a finite"),
    case("clip-inf", "train", *TRAIN, "algo.clip_epsilon=inf", says="algo.clip_epsilon=inf: must be a finite"),
    case("std-decay-nan", "train", *TRAIN, "algo.action_std_decay=nan", says="algo.action_std_decay=nan: must be a "
         "finite number >= 0"),
    case("fd-segments-overflow", "train", *TRAIN, "algo.fd.num_segments=200", says="algo.fd.num_segments=200: must "
         "be <= 128"),
    case("hidden-too-wide", "train", *TRAIN, "algo.hidden_sizes=[100000000]", says="algo.hidden_sizes=[100000000]: "
         "must be layers at most"),
    case("checkpoint-interval", "train", *TRAIN, "checkpoint.interval_frames=0",
         says="checkpoint.interval_frames=0: must be an integer >= 1"),
    case("collector-workers", "train", *TRAIN, "collector.num_workers=0", says="collector.num_workers=0: must be"),
    case("logger-interval", "train", *TRAIN, "logger.interval_frames=-1", says="logger.interval_frames=-1: must be"),
    case("planner-resolution-nan", "plan", "env=simple", "env.initial_heading=0.7", "planner.xy_resolution=nan",
         says="planner.xy_resolution=nan: must be a finite number of metres > 0"),
    case("planner-yaw-rates-nan", "plan", "env=simple", "env.initial_heading=0.7", "planner.yaw_rates=[nan]",
         says="planner.yaw_rates=[nan]: must be fractions of omega_max in [-1, 1]"),
    case("planner-expansions", "plan", "env=simple", "env.initial_heading=0.7", "planner.max_expansions=-5",
         says="max_expansions >= 1"),
    case("heading-inf", "fly", "map=simple", "heading=inf", says="heading=inf: must be a finite number"),
    case("refine-slack-nan", "fly", "map=simple", "num_threads=1", "refine_slack=nan",
         says="refine_slack=nan: must be a finite number"),
    # Hydra's own composition errors, each one line.
    case("wrong-type", "train", *TRAIN, "seed=abc", says="seed=abc: Value 'abc' of type 'str' could not be converted"),
    case("no-such-group-option", "evaluate", "env=nowhere", says="env=nowhere: no such option of env (available: "),
    case("malformed-override", "fly", "map", says="map: cannot be parsed (missing EQUAL"),
    # A device this machine does not have: refused before anything runs.
    *([] if CUDA else [
        case("cuda-train", "train", *TRAIN, "device=cuda", says="device='cuda': CUDA is not available"),
        case("cuda-fly", "fly", "map=simple", "device=cuda:1", says="device='cuda:1': CUDA is not available"),
    ]),
    case("device-garbage", "evaluate", "device=cuda:x", says="device='cuda:x': must be auto, cpu or cuda"),
    # Faults mid-run: one line naming the file and the OS error (and the last good checkpoint), exit 1.
    case("full-disk-train", "train", *TINY, "env=simple", "checkpoint.interval_frames=256", code=1,
         fault="full_disk_after_2", group="faults",
         says="No space left on device [errno 28]; the last good checkpoint is "),
    case("full-disk-fly", "fly", "map=simple", code=1, fault="full_disk", group="faults",
         says="path.json: No space left on device [errno 28]"),
    case("out-of-memory", "train", *TINY, "env.observation=sensor", "env.n_rays=100000000", code=1, group="faults",
         says="out of memory (RuntimeError: "),
    case("bug", "fly", "map=simple", code=1, fault="bug", group="faults",
         says="unexpected failure (RuntimeError: boom); the traceback is in "),
    case("ctrl-c-composing", "fly", "map=simple", code=130, fault="ctrl_c_composing", group="faults",
         says="interrupted (Ctrl-C)"),
    case("ctrl-c-starting", "fly", "map=simple", code=130, fault="ctrl_c_starting", group="faults",
         says="interrupted (Ctrl-C) before the run started"),
]


def compare_cases(root: Path) -> list[dict[str, Any]]:
    """compare on run dirs of another shape, a bad option, an output it cannot write (written under ``root``)."""
    good = root / "good"
    (good / ".hydra").mkdir(parents=True)
    (good / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(["seed=0"]))
    (good / "summary.json").write_text(json.dumps({"algo": "ppo", "env": "mixed", "seed": 0, "success_rate": 0.5,
                                                   "average_reward": 1.0, "path_length": None}))
    shapes = {"list-summary": ("summary.json", "[1, 2]"), "string-rate": ("summary.json", '{"success_rate": "half"}'),
              "no-evaluations": ("evaluations.json", '{"evals": []}'), "truncated": ("summary.json", '{"seed": '),
              "overrides-dict": (".hydra/overrides.yaml", "a: 1")}
    cases = []
    for name, (file, text) in shapes.items():
        run = root / name
        (run / ".hydra").mkdir(parents=True)
        (run / "summary.json").write_text((good / "summary.json").read_text())
        (run / file).write_text(text)
        cases.append(case(f"compare-{name}", "compare", str(run), says=f"{run / file}: ", group="compare"))
    return [
        *cases,
        case("compare-reps-0", "compare", str(good), "--reps", "0", says="argument --reps: '0': an integer in [1, ",
             group="compare"),
        case("compare-seed", "compare", str(good), "--seed", "-1", says="argument --seed: '-1'", group="compare"),
        case("compare-plot-unwritable", "compare", str(good), "--plot", "/proc/uav_rl/curves.png",
             says="--plot /proc/uav_rl/curves.png: its folder /proc/uav_rl does not exist", group="compare"),
        case("compare-plot-denied", "compare", str(good), "--plot", str(root / "curves.png"), fault="plot_denied",
             says=f"--plot {root / 'curves.png'}: cannot be written (Permission denied)", group="compare"),
        case("compare-profile-under-a-file", "compare", str(good), "--profile", str(good / "summary.json" / "p.png"),
             says=f"--profile {good / 'summary.json' / 'p.png'}: its folder {good / 'summary.json'} is not a directory",
             group="compare"),
        case("compare-json-dir", "compare", str(good), "--json", str(root), says=f"--json {root}: is a directory",
             group="compare"),
    ]


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    workdir = tmp_path_factory.mktemp("hostile")
    every = [*CASES, *compare_cases(workdir / "runs")]
    for item in every:  # each case its own run dir, so that leftovers of one never meet another
        if item["app"] != "compare":
            item["argv"] = [*item["argv"], f"hydra.run.dir={workdir / 'run' / item['name']}"]
    groups: dict[str, list[dict[str, Any]]] = {}
    for item in every:
        groups.setdefault(item["group"], []).append(item)
    found = run_children(groups, workdir)
    return {item["name"]: {**item, **found[item["name"]], "workdir": workdir} for item in every}


def assert_one_line(result: dict[str, Any]) -> str:
    """The case's exit code, exactly one ``error:`` line on stderr holding what the case says, no traceback."""
    stderr = result["stderr"]
    assert result["code"] == result["expect"], (result["code"], stderr[-2000:])
    assert "Traceback" not in stderr + result["stdout"], stderr
    errors = [line for line in stderr.splitlines() if ERROR_LINE.match(line)]
    assert len(errors) == 1, stderr
    assert result["says"] in errors[0], errors[0]
    return errors[0]


ALL_NAMES = [c["name"] for c in CASES] + [
    f"compare-{n}" for n in ("list-summary", "string-rate", "no-evaluations", "truncated", "overrides-dict",
                             "reps-0", "seed", "plot-unwritable", "plot-denied", "profile-under-a-file", "json-dir")]


@pytest.mark.parametrize("name", ALL_NAMES)
def test_each_cause_is_one_line_and_its_exit_code(name: str, results: dict[str, dict[str, Any]]) -> None:
    result = results[name]
    line = assert_one_line(result)
    lines = [line for line in result["stderr"].splitlines() if line.strip()]
    if result["expect"] == 2:  # refused input: nothing else on stderr, and no run dir left behind
        assert lines == [line], result["stderr"]
        assert not (result["workdir"] / "run" / name).exists()


def test_a_bug_names_the_log_holding_its_traceback(results: dict[str, dict[str, Any]]) -> None:
    line = assert_one_line(results["bug"])
    log = Path(line.rsplit("the traceback is in ", 1)[1])
    assert log.name == "fly.log" and log.parent == results["bug"]["workdir"] / "run" / "bug"
    assert "RuntimeError: boom" in log.read_text() and "Traceback" in log.read_text()
    assert json.loads((log.parent / "failed.json").read_text())["exit_code"] == 1


def test_a_full_disk_keeps_the_last_good_checkpoint(results: dict[str, dict[str, Any]]) -> None:
    run = results["full-disk-train"]["workdir"] / "run" / "full-disk-train"
    line = assert_one_line(results["full-disk-train"])
    assert f"cannot write {run / 'checkpoints'}" in line and line.endswith(str(run / "checkpoints" / "last.pt"))
    state = torch.load(run / "checkpoints" / "last.pt", weights_only=True)  # whole: written before the disk filled
    assert state["format"] == "uav-rl-checkpoint-v1"
    assert not [p.name for p in (run / "checkpoints").iterdir() if p.name.endswith(".tmp")]


def python_m(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          preexec_fn=capped)


@pytest.mark.parametrize("run_dir", ["/proc/uav_rl_run", "FILE"])
def test_a_run_dir_that_cannot_be_made_is_one_line(run_dir: str, tmp_path: Path) -> None:
    if run_dir == "FILE":
        run_dir = str(tmp_path / "a_file")
        Path(run_dir).write_text("not a directory")
    done = python_m("uav_rl.plan", "env=simple", "env.initial_heading=0.7", f"hydra.run.dir={run_dir}", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert [line for line in done.stderr.splitlines() if line.strip()] == [done.stderr.strip()]
    assert done.stderr.startswith(f"error: {run_dir}: ") and "hydra.run.dir" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_bug_in_every_job_of_a_sweep_leaves_failed_json_and_no_traceback(tmp_path: Path) -> None:
    cases = [{"name": "sweep", "app": "train", "fault": "bug_in_a_sweep",
              "argv": ["-m", *TRAIN, "seed=0,1", f"hydra.sweep.dir={tmp_path / 'sweep'}",
                       "hydra.sweep.subdir=${hydra.job.num}"]}]
    result = run_children({"sweep": cases}, tmp_path)["sweep"]
    assert result["code"] == 1 and "Traceback" not in result["stderr"], result["stderr"]
    for job in ("0", "1"):
        failed = json.loads((tmp_path / "sweep" / job / "failed.json").read_text())
        assert failed["exit_code"] == 1 and failed["error"].startswith("unexpected failure (ZeroDivisionError: in "
                                                                       "every job)")
    assert result["stderr"].splitlines()[-1].startswith("error: JobFailed: the job failed with exit code 1")


@pytest.mark.slow  # ~1 min: a sweep of one Optuna trial
def test_the_optuna_study_file_lands_in_the_sweep_dir(tmp_path: Path) -> None:
    pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")
    tiny = [o for o in TINY if not o.startswith(("algo.frames_per_batch", "algo.minibatch_size"))]
    done = python_m("uav_rl.train", "-m", "hydra/sweeper=fdppo_search", "hydra.sweeper.n_trials=1", *tiny,
                    "algo.frames_per_batch=512", "hydra.sweep.dir=sweep", "hydra.sweep.subdir=${hydra.job.num}",
                    cwd=tmp_path, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.db")) == ["sweep/fdppo_search.db"]


@pytest.mark.slow  # ~1 min: flies batches of 1024 episodes under the cap, then is stopped
def test_twenty_million_episodes_stream_under_the_memory_cap(tmp_path: Path) -> None:
    """eval.episodes=20000000 once allocated 11 GB at once; now it flies 1024 at a time under the 4 GiB cap (it
    would take hours: the test stops it once several batches have flown)."""
    child = subprocess.Popen([sys.executable, "-m", "uav_rl.evaluate", "eval.episodes=20000000", "hydra.run.dir=run"],
                             cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=capped)
    try:
        child.wait(timeout=60)
    except subprocess.TimeoutExpired:
        child.send_signal(signal.SIGKILL)
    _, stderr = child.communicate()
    assert child.returncode == -signal.SIGKILL, stderr[-2000:]  # still flying when stopped: no MemoryError, no exit
    assert "error" not in stderr and "Traceback" not in stderr


class TurnLeft(torch.nn.Module):
    """A policy that always turns at half the yaw-rate bound (episodes of different lengths on the mixed map)."""

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.full((observation.shape[0], 1), 0.5)


def test_episodes_stream_in_batches_of_the_env_and_merge_in_order() -> None:
    """10 episodes on a 4-UAV env fly as 4 + 4 + 2: the outcomes are the batches' (the last one first, whose paths
    are kept and line up with it), and 4 or fewer episodes are the one batch they always were."""
    env = UAVEnv("mixed", num_envs=4, seed=3)
    policy = TensorDictModule(TurnLeft(), in_keys=["observation"], out_keys=["action"])
    env.set_seed(3)
    streamed = run_episodes(env, policy, episodes=10)
    env.set_seed(3)
    batches = [run_episodes(env, policy) for _ in range(3)]
    order = [batches[2], batches[0], batches[1]]
    for name in ("success", "collision", "path_length", "steps", "initial_heading", "episode_reward"):
        expected = torch.cat([order[0].__dict__[name][:2], order[1].__dict__[name], order[2].__dict__[name]])
        assert torch.equal(streamed.__dict__[name], expected), name
    assert streamed.metrics()["episodes"] == 10
    assert len(streamed.trajectories) == len(streamed.yaw_rates) == 2  # the last batch's, bounded by the batch
    for i in range(2):
        assert torch.equal(streamed.trajectories[i], batches[2].trajectories[i])
        assert len(streamed.trajectories[i]) == int(streamed.steps[i]) + 1
    env.set_seed(3)
    one = run_episodes(env, policy, episodes=4)
    assert torch.equal(one.path_length, batches[0].path_length) and len(one.trajectories) == 4
    assert episode_envs(20_000_000) == EPISODE_BATCH and episode_envs(200) == 200
