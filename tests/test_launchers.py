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
