"""bench.study: the stages file, where generated sections go, and the reward-robustness stages end to end at a
tiny budget (sweep, then the generated section)."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest

from bench.common import command, write_section
from bench.study.reward import report_reward
from bench.study.run import run_stage
from bench.study.stages import STAGES, Stage, Study, expected_runs, load_stages
from tests.helpers import ROOT, TINY_SWEEP


@pytest.fixture()
def study(tmp_path: Path) -> Study:
    """The study with its reward stages shrunk to 3 tiny runs, its sweeps and docs in ``tmp_path``."""
    (tmp_path / "docs" / "figures").mkdir(parents=True)
    stages = {**STAGES,
              "reward_scale": replace(STAGES["reward_scale"], title="tiny", overrides=(
                  "env=mixed", "algo=ppo,fdppo_normalized", "env.reward.scale=10", "seed=0", *TINY_SWEEP)),
              "reward_bonus": replace(STAGES["reward_bonus"], title="tiny", overrides=(
                  "env=mixed", "algo=ppo_popart", "env.reward.goal_bonus=100", "seed=0", *TINY_SWEEP))}
    return Study(stages=stages, sweeps=tmp_path / "multirun", docs=tmp_path / "docs", jobs=2)


@pytest.mark.slow  # 3 tiny training runs and their report (~1-2 min on 2 cores): CI runs it in `make test-slow`
def test_reward_stages_run_and_write_their_section(study: Study, tmp_path: Path) -> None:
    for stage in ("reward_scale", "reward_bonus"):
        run_stage(study, stage)
    assert len(list((tmp_path / "multirun").rglob("summary.json"))) == 3
    report_reward(study)
    text = (tmp_path / "docs" / "studies" / "study.md").read_text()  # on no page yet: the study's own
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
    assert "](../figures/study_reward_scale.png)" in text  # the page sits one folder below docs/
    assert (tmp_path / "docs" / "figures" / "study_reward_scale.png").stat().st_size > 1000
    assert str(tmp_path) not in text


def test_generalist_variants_are_the_swept_overrides_seeds_aside() -> None:
    assert STAGES["generalist"].varied() == ["env.observation", "env.reward.shaping"]
    assert STAGES["generalist_cue"].varied() == ["env.geodesic.inflation", "env.reward.shaping"]
    assert STAGES["paper_paths"].varied() == ["env", "env.observation"]
    assert STAGES["generalist_shielded"].shielded and not STAGES["generalist"].shielded


def test_the_stages_file_holds_every_stage_with_its_report() -> None:
    assert len(STAGES) == 35
    assert list(STAGES)[:3] == ["defaults", "paper", "ablation"]
    reports = {name: stage.report for name, stage in STAGES.items()}
    assert sum(report == "generalist" for report in reports.values()) == 22
    assert [n for n, r in reports.items() if r == "paper_paths"] == [
        "paper_paths", "paper_paths_shaping", "paper_paths_length", "paper_paths_length_dense", "paper_paths_shielded"]
    assert [n for n, r in reports.items() if r == "reward"] == ["reward_scale", "reward_bonus"]
    assert STAGES["generalist_moving"].suites == ("heldout", "moving", "paper")
    assert {n: s.table2 for n, s in STAGES.items() if s.table2} == {"defaults": "defaults", "paper": "paper preset"}
    assert STAGES["defaults"].overrides == ("env=simple,mixed,dense", "algo=ppo,fdppo", "seed=0,1,2,3,4")
    # 3 k x 3 weights x 2 critics x 3 seeds; a list value's commas do not split it: 2 ray counts x 2 networks x 5
    assert STAGES["ablation"].runs == 54
    assert STAGES["generalist_capacity"].runs == 20
    assert STAGES["update_size"].runs == 60 and STAGES["update_size"].varied() == [
        "algo", "algo.minibatch_size", "algo.epochs"]
    assert expected_runs(["algo.hidden_sizes=[64,64],[128,128]", "seed=0,1,2"]) == 6


def test_a_stage_with_an_unknown_field_or_report_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "stages.yaml"
    path.write_text("one:\n  title: t\n  overrides: [seed=0]\n  repport: table\n")
    with pytest.raises(ValueError, match=r"stage one: unknown fields \['repport'\]"):
        load_stages(path)
    with pytest.raises(ValueError, match="report='tables'"):
        Stage(name="one", title="t", overrides=("seed=0",), report="tables")  # type: ignore[arg-type]


def test_a_section_is_rewritten_on_the_page_that_holds_it(tmp_path: Path) -> None:
    docs = tmp_path / "docs"
    (docs / "studies").mkdir(parents=True)
    page = docs / "studies" / "planner.md"
    page.write_text("# Planner\n\nBefore.\n\n<!-- refine:start -->\nold\n<!-- refine:end -->\n\nAfter.\n")
    (docs / "RESULTS.md").write_text("# Results\n")
    written = write_section("refine", "### new\n\n![paths](figures/refine.png)", path=docs / "RESULTS.md", docs=docs)
    assert written == page
    text = page.read_text()
    assert "old" not in text and text.startswith("# Planner\n\nBefore.\n\n<!-- refine:start -->")
    assert text.endswith("### new\n\n![paths](../figures/refine.png)\n<!-- refine:end -->\n\nAfter.\n")
    assert (docs / "RESULTS.md").read_text() == "# Results\n"  # the default page is for sections found nowhere
    assert write_section("fresh", "body", path=docs / "RESULTS.md", docs=docs) == docs / "RESULTS.md"
    assert (docs / "RESULTS.md").read_text().endswith("body\n<!-- fresh:end -->\n")
    (docs / "RESULTS.md").write_text("<!-- refine:start -->\n<!-- refine:end -->\n")
    with pytest.raises(ValueError, match=r"section 'refine' is on 2 pages: RESULTS.md, studies/planner.md"):
        write_section("refine", "body", docs=docs)


def test_the_command_line_a_section_shows_names_the_module_and_no_machine_path(
        monkeypatch: pytest.MonkeyPatch) -> None:
    main = SimpleNamespace(__spec__=SimpleNamespace(name="bench.study.refine_suite"))
    monkeypatch.setitem(sys.modules, "__main__", main)
    monkeypatch.setattr(sys, "argv", [str(ROOT / "bench" / "study" / "refine_suite.py"), "--suites", "heldout",
                                      "/scratch/someone/fresh_9500000", f"--out={ROOT}/multirun/study/x",
                                      "--set", "epochs=16 iterations=10"])
    assert command() == ("python -m bench.study.refine_suite --suites heldout …/fresh_9500000 "
                         "--out=multirun/study/x --set 'epochs=16 iterations=10'")
    monkeypatch.setitem(sys.modules, "__main__", SimpleNamespace(__spec__=SimpleNamespace(name="bench.study.__main__")))
    monkeypatch.setattr(sys, "argv", [str(ROOT / "bench" / "study" / "__main__.py"), "--report-only"])
    assert command() == "python -m bench.study --report-only"
