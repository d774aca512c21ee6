"""Sweeps on other Hydra launchers: submitit's local executor end to end; a missing plugin is one line."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_study import TINY_SWEEP, load_study
from tests.test_train import ROOT


def test_a_launcher_whose_plugin_is_missing_is_one_line_naming_the_install(monkeypatch: pytest.MonkeyPatch) -> None:
    study = load_study()
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "hydra_plugins.hydra_ray_launcher" else find_spec(name, *a))
    with pytest.raises(SystemExit) as error:
        study.launcher_overrides("ray", 2)
    assert str(error.value) == "error: --launcher ray needs hydra-ray-launcher: pip install 'uav-rl[cluster]'"
    assert study.launcher_overrides("joblib", 3) == ["hydra/launcher=joblib", "hydra.launcher.n_jobs=3"]


@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
                    reason="the cluster extra is not installed (pip install 'uav-rl[cluster]')")
def test_two_jobs_through_submitit_local(tmp_path: Path) -> None:
    study = load_study()
    sweep = tmp_path / "sweep"
    command = [sys.executable, "-m", "uav_rl.train", "-m", *study.launcher_overrides("submitit_local", 2),
               "logger=csv", "progress=false", "seed=0,1", *TINY_SWEEP, f"hydra.sweep.dir={sweep}"]
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    summaries = sorted(sweep.rglob("summary.json"))
    assert len(summaries) == 2
    assert sorted(json.loads(s.read_text())["seed"] for s in summaries) == [0, 1]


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
