"""bench/study.py's reward-robustness stages, end to end at a tiny budget: sweep, then the generated section."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

from tests.test_train import ROOT, TINY

# Run dirs named by job number: a dozen overrides would make Hydra's override_dirname longer than a file name.
TINY_SWEEP = [o for o in TINY if not o.startswith(("logger=", "progress="))] + [
    "logger.interval_frames=1", "hydra.sweep.subdir=${hydra.job.num}"]


def load_study():
    """bench/study.py as a module (bench/ is not a package: its own imports need it on the path)."""
    sys.path.insert(0, str(ROOT / "bench"))
    try:
        spec = importlib.util.spec_from_file_location("study_under_test", ROOT / "bench" / "study.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(ROOT / "bench"))
    return module


@pytest.fixture()
def study(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    module = load_study()
    (tmp_path / "docs" / "figures").mkdir(parents=True)
    monkeypatch.setattr(module, "DOCS", tmp_path / "docs")
    monkeypatch.setattr(module, "RESULTS", tmp_path / "docs" / "RESULTS.md")
    monkeypatch.setattr(module, "sweep_dir", lambda stage: tmp_path / "multirun" / stage)
    monkeypatch.setitem(module.STAGES, "reward_scale", (
        ["env=mixed", "algo=ppo,fdppo_normalized", "env.reward.scale=10", "seed=0", *TINY_SWEEP], "tiny"))
    monkeypatch.setitem(module.STAGES, "reward_bonus", (
        ["env=mixed", "algo=ppo_popart", "env.reward.goal_bonus=100", "seed=0", *TINY_SWEEP], "tiny"))
    return module


@pytest.mark.slow  # 5 tiny training runs and their report (~1-2 min on 2 cores): CI runs it in `make test-slow`
def test_reward_stages_run_and_write_their_section(study, tmp_path: Path) -> None:
    for stage in ("reward_scale", "reward_bonus"):
        study.run_stage(stage, jobs=2, force=False)
    assert len(list((tmp_path / "multirun").rglob("summary.json"))) == 3
    study.report_reward(jobs=2)
    text = (tmp_path / "docs" / "RESULTS.md").read_text()
    assert "<!-- study-reward-scale:start -->" in text and "<!-- study-reward-scale:end -->" in text
    for cell in ("reward scale 10, goal bonus 10", "reward scale 1, goal bonus 100"):
        assert f"#### {cell}" in text
    scale10 = text.split("#### reward scale 10, goal bonus 10")[1].split("####")[0]
    rows = {line.split(" | ")[0].strip("| "): line for line in scale10.splitlines() if line.startswith("| ")}
    assert set(rows) >= {"ppo", "fdppo_normalized"}
    assert rows["ppo"].split(" | ")[6] == "–"  # P(ppo > ppo) is not a comparison
    probability = float(rows["fdppo_normalized"].split(" | ")[6].split()[0])
    assert 0.0 <= probability <= 1.0
    saturation = rows["fdppo_normalized"].split(" | ")[7]
    assert saturation != "–" and 0.0 <= float(saturation) <= 100.0  # FD diagnostics read from the csv logs
    assert rows["ppo"].split(" | ")[7] == "–"  # no decomposition, no saturation
    assert "Best FD-PPO here: **fdppo_normalized**" in scale10
    assert (tmp_path / "docs" / "figures" / "study_reward_scale.png").stat().st_size > 1000


def test_generalist_variants_are_the_swept_overrides_seeds_aside() -> None:
    study = load_study()
    assert study.varied("generalist") == ["env.observation", "env.reward.shaping"]
    assert study.varied("generalist_cue") == ["env.geodesic.inflation", "env.reward.shaping"]
    assert study.varied("paper_paths") == ["env", "env.observation"]
    assert set(study.GENERALIST_STAGES) <= set(study.STAGES)
