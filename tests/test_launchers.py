"""Sweeps on other Hydra launchers (submitit's local executor, a local Ray instance) end to end; a failed job
leaves the others' outputs and ``compare`` lists it; a missing plugin is one line."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench.study.run import launcher_overrides
from tests.helpers import ROOT, TINY_SWEEP


def test_a_launcher_whose_plugin_is_missing_is_one_line_naming_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "hydra_plugins.hydra_ray_launcher" else find_spec(name, *a))
    with pytest.raises(SystemExit) as error:
        launcher_overrides("ray", 2)
    assert str(error.value) == "error: --launcher ray needs hydra-ray-launcher: pip install 'uav-rl[cluster]'"
    assert launcher_overrides("joblib", 3) == ["hydra/launcher=joblib", "hydra.launcher.n_jobs=3"]


@pytest.mark.slow  # a real launcher (1-6 min on 2 cores): CI runs it in `make test-slow`
@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
                    reason="the cluster extra is not installed (pip install 'uav-rl[cluster]')")
def test_two_jobs_through_submitit_local(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    command = [sys.executable, "-m", "uav_rl.train", "-m", *launcher_overrides("submitit_local", 2),
               "logger=csv", "progress=false", "seed=0,1", *TINY_SWEEP, f"hydra.sweep.dir={sweep}"]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    summaries = sorted(sweep.rglob("summary.json"))
    assert len(summaries) == 2
    assert sorted(json.loads(s.read_text())["seed"] for s in summaries) == [0, 1]


FAILING_FIRST = ["env.num_envs=7,8"]
"""A 2-job sweep whose job 0 is refused at once (256 frames per batch over 7 envs) and whose job 1 trains."""


def sweep_with_a_failed_job(tmp_path: Path, launcher: list[str]) -> Path:
    """Run :data:`FAILING_FIRST` on ``launcher``: Hydra reports the failed job, job 1 finishes regardless."""
    sweep = tmp_path / "sweep"
    tiny = [o for o in TINY_SWEEP if not o.startswith("env.num_envs")]
    command = [sys.executable, "-m", "uav_rl.train", "-m", *launcher, "logger=csv", "progress=false",
               *FAILING_FIRST, *tiny, f"hydra.sweep.dir={sweep}"]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 1, result.stderr[-2000:]
    assert "error: algo.frames_per_batch=256: must be a multiple of env.num_envs (7)" in result.stderr
    assert "JobFailed: the job failed with exit code 2; see failed.json in its run dir" in result.stderr
    assert json.loads((sweep / "0" / "failed.json").read_text()) == {
        "exit_code": 2, "error": "algo.frames_per_batch=256: must be a multiple of env.num_envs (7)"}
    assert json.loads((sweep / "1" / "summary.json").read_text())["frames"] > 0  # the other job's outputs
    return sweep


def test_a_failed_job_leaves_the_others_and_compare_lists_it(tmp_path: Path) -> None:
    sweep = sweep_with_a_failed_job(tmp_path, [])  # Hydra's basic launcher: the jobs one after the other
    (sweep / "2" / ".hydra").mkdir(parents=True)  # a job that never wrote anything (killed, or still running)
    (sweep / "2" / ".hydra" / "overrides.yaml").write_text("- env.num_envs=16\n")
    (sweep / "2" / ".hydra" / "hydra.yaml").write_text("hydra:\n  job:\n    name: train\n")
    result = subprocess.run([sys.executable, "-m", "uav_rl.compare", str(sweep)], cwd=ROOT, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "| 1 |" in result.stdout.split("Unfinished jobs")[0]  # the finished run's row: 1 seed
    tail = result.stdout.split("Unfinished jobs: 1 failed, 1 without a result (still running, or killed)")[1]
    assert "| 0 | logger=csv progress=False env.num_envs=7" in tail
    assert "| 2 | algo.frames_per_batch=256: must be a multiple of env.num_envs (7) |" in tail
    assert "| 2 | env.num_envs=16 | – | no summary.json or failed.json |" in tail


@pytest.mark.slow  # a real launcher (1-6 min on 2 cores): CI runs it in `make test-slow`
@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None,
                    reason="the cluster extra is not installed (pip install 'uav-rl[cluster]')")
def test_two_jobs_through_a_local_ray_instance_and_a_failed_one_loses_nothing(tmp_path: Path) -> None:
    """Job 0 fails at once while job 1 trains: job 1 still finishes and writes its outputs (a job that exited
    inside its Ray task would have ended the sweep at the first ``ray.get``)."""
    sweep_with_a_failed_job(tmp_path, launcher_overrides("ray", 2))


@pytest.mark.slow  # a real launcher (1-6 min on 2 cores): CI runs it in `make test-slow`
@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_optuna_sweeper") is None,
                    reason="the search extra is not installed (pip install 'uav-rl[search]')")
def test_two_optuna_trials_write_their_results_and_a_study_that_resumes(tmp_path: Path) -> None:
    import optuna
    import yaml

    storage = f"sqlite:///{tmp_path / 'search.db'}"
    tiny = [o for o in TINY_SWEEP if not o.startswith(("algo.frames_per_batch", "algo.minibatch_size"))] + [
        "algo.frames_per_batch=512"]  # the search picks the minibatch (128, 256 or 512)

    def search(trials: int, sweep: Path) -> subprocess.CompletedProcess:
        command = [sys.executable, "-m", "uav_rl.train", "-m", "hydra/sweeper=fdppo_search",
                   f"hydra.sweeper.n_trials={trials}", f"hydra.sweeper.storage={storage}", "logger=none",
                   "progress=false", *tiny, f"hydra.sweep.dir={sweep}"]
        return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)

    first = search(2, tmp_path / "first")
    assert first.returncode == 0, first.stderr[-2000:]
    results = yaml.safe_load((tmp_path / "first" / "optimization_results.yaml").read_text())
    assert set(results["best_params"]) == {"algo.fd.k", "algo.fd.weights", "algo.lr_actor", "algo.gamma",
                                           "algo.lmbda", "algo.minibatch_size"}
    assert -0.01 <= results["best_value"] <= 1.0  # success minus at most 0.01 for frames to target
    resumed = search(1, tmp_path / "again")  # the same storage and study name: one more trial in the same study
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    study = optuna.load_study(study_name="fdppo_search", storage=storage)
    assert len(study.trials) == 3 and all(t.state.name == "COMPLETE" for t in study.trials)
