"""The benchmark and fly CLIs: every field on a small suite, SPL by hand, several checkpoints, bad input."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest
import torch

from tests.helpers import TINY, cli, make_config
from uav_rl.benchmark import SUITES_DIR, suite_maps
from uav_rl.evaluation import CLEARANCE_KEYS, EpisodeResults
from uav_rl.references import spl
from uav_rl.train import train

MAP_KEYS = {"map", "episodes", "success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate", "path_length",
            "lower_bound", "path_ratio_lower_bound", "path_ratio_planner", "planner_episodes", "spl",
            "moving_collision_rate", "min_separation", "decision_path_length", *CLEARANCE_KEYS}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("tiny")
    train(make_config(*TINY, "env=simple"), folder)
    return folder


def results(success: list[bool], paths: list[float]) -> EpisodeResults:
    n = len(success)
    flags = torch.tensor(success)
    zeros = torch.zeros(n)
    return EpisodeResults(success=flags, collision=~flags, out_of_bounds=torch.zeros(n, dtype=torch.bool),
                          timeout=torch.zeros(n, dtype=torch.bool), episode_reward=zeros,
                          path_length=torch.tensor(paths), steps=zeros, mean_abs_omega=zeros, initial_heading=zeros)


def test_spl_by_hand() -> None:
    # bound 100: 1 * 100/100, 1 * 100/200, a failure counts 0, and a "shorter than the bound" path counts 1.
    assert spl(results([True, True, False, True], [100.0, 200.0, 50.0, 90.0]), 100.0) == pytest.approx(2.5 / 4)
    assert spl(results([True], [120.0]), math.inf) is None


def test_checkpoint_lists_are_read_and_an_empty_one_is_refused() -> None:
    from uav_rl.benchmark import checkpoints_of
    from uav_rl.config import ConfigError

    assert checkpoints_of(None) == [None] and checkpoints_of("a") == ["a"] and checkpoints_of(["a", None]) == ["a", None]
    with pytest.raises(ConfigError, match=r"^checkpoint=\[\]: give a checkpoint"):
        checkpoints_of([])


def test_the_hybrid_astar_reference_is_searched_once_per_map_and_heading(monkeypatch: pytest.MonkeyPatch) -> None:
    from types import SimpleNamespace

    from uav_rl import references
    from uav_rl.env import EnvConfig
    from uav_rl.env.maps import load_map

    calls = []

    def fake_plan(spec, *, initial_heading, env_config):
        calls.append(initial_heading)
        return SimpleNamespace(success=initial_heading < 1.0, path_length=400.0 + initial_heading)

    monkeypatch.setattr(references, "plan", fake_plan)
    monkeypatch.setattr(references, "_PLANNED", {})
    spec = load_map("mixed")
    assert references.planner_length(spec, 0.5, EnvConfig()) == 400.5
    assert references.planner_length(spec, 0.5, EnvConfig()) == 400.5  # memoised
    assert references.planner_length(spec, 2.0, EnvConfig()) is None  # no path found is remembered too
    assert references.planner_length(spec, 2.0, EnvConfig()) is None
    assert references.planner_length(spec, 0.5, EnvConfig(speed=10.0)) == 400.5  # other kinematics: searched again
    assert calls == [0.5, 2.0, 0.5]


def test_suites_are_there_and_frozen() -> None:
    assert [p.stem for p in suite_maps("paper")] == ["dense", "mixed", "simple"]
    moving = suite_maps("moving")
    assert len(moving) >= 12
    from uav_rl.env import load_map

    for path in moving:
        spec = load_map(path)  # validated on load
        assert len(spec.moving) >= 2, path.name  # type: ignore[union-attr]
    heldout = suite_maps("heldout")
    assert len(heldout) >= 24 and {p.stem.split("_")[1] for p in heldout} == {"sparse", "medium", "dense", "trap"}
    assert suite_maps(str(SUITES_DIR / "paper")) == suite_maps("paper")


def test_benchmark_writes_every_field_for_two_checkpoints(run_dir: Path, tmp_path: Path) -> None:
    suite = tmp_path / "suite"
    suite.mkdir()
    shutil.copy(SUITES_DIR / "paper" / "simple.yaml", suite)
    shutil.copy(SUITES_DIR / "heldout" / "00_sparse.yaml", suite)
    out = tmp_path / "out"
    result = cli("uav_rl.benchmark", f"checkpoint=[{run_dir},{run_dir / 'checkpoints' / 'last.pt'}]",
                 f"suite={suite}", "episodes=4", "planner_episodes=1", f"hydra.run.dir={out}")
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads((out / "benchmark.json").read_text())
    assert [c["checkpoint"] for c in report["checkpoints"]] == [str(run_dir / "checkpoints" / "best.pt"),
                                                               str(run_dir / "checkpoints" / "last.pt")]
    for run in report["checkpoints"]:
        assert [m["map"] for m in run["maps"]] == ["00_sparse", "simple"]
        for row in run["maps"]:
            assert set(row) == MAP_KEYS and row["episodes"] == 4
            rates = [row[k] for k in ("success_rate", "collision_rate", "out_of_bounds_rate", "timeout_rate")]
            assert sum(rates) == pytest.approx(1.0)
            assert row["lower_bound"] > 0 and 0 <= row["spl"] <= row["success_rate"]
        assert run["mean"]["maps"] == 2
    assert (out / "benchmark.png").is_file()
    assert "| **mean** |" in result.stdout and str(out) in result.stdout


@pytest.mark.slow  # ~25 s: fly's CLI five times (the default suite is at its 10 minutes; CI runs it in make test-slow)
def test_fly_writes_its_path_and_refuses_bad_input(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "fly"
    result = cli("uav_rl.fly", "map=simple", "heading=0.5", f"checkpoint={run_dir}", f"hydra.run.dir={out}")
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads((out / "path.json").read_text())
    assert {"success", "outcome", "path_length", "steps", "path", "yaw_rates"} <= set(report)
    assert report["initial_heading"] == pytest.approx(0.5)
    assert len(report["path"]) == report["steps"] + 1 and len(report["yaw_rates"]) == report["steps"]
    assert report["decision_path_length"] == pytest.approx(15.0 * report["steps"])
    assert 15.0 * (report["steps"] - 1) < report["path_length"] <= report["decision_path_length"]
    assert (out / "path.png").is_file()
    assert result.stdout.startswith(f"{report['outcome']}: {report['path_length']:.1f} m in {report['steps']} steps")
    for bad, message in (("map=nowhere.yaml", "error: map='nowhere.yaml': file not found"),
                         ("heading=inf", "error: heading=inf: must be a finite number of radians (or null)"),
                         (f"checkpoint={tmp_path / 'missing.pt'}", "error: checkpoint=")):
        args = ["map=simple", f"checkpoint={run_dir}", bad, f"hydra.run.dir={tmp_path / 'bad'}"]
        refused = cli("uav_rl.fly", *args)
        assert refused.returncode == 2, refused.stderr
        lines = refused.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(message), refused.stderr
        assert not (tmp_path / "bad").exists()


def one_map_suite(tmp_path: Path) -> Path:
    """A suite folder holding the held-out suite's 00_sparse alone."""
    suite = tmp_path / "suite"
    suite.mkdir()
    shutil.copy(SUITES_DIR / "heldout" / "00_sparse.yaml", suite)
    return suite


def test_benchmark_and_fly_inside_the_shield(run_dir: Path, tmp_path: Path) -> None:
    suite = one_map_suite(tmp_path)
    out = tmp_path / "out"
    result = cli("uav_rl.benchmark", f"checkpoint={run_dir}", f"suite={suite}", "episodes=4", "planner_episodes=0",
                 "shield=true", f"hydra.run.dir={out}")
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads((out / "benchmark.json").read_text())
    (row,) = report["checkpoints"][0]["maps"]
    assert report["shield"] is True and set(row) == MAP_KEYS | {"shield_rate"} and 0 <= row["shield_rate"] <= 1
    assert report["checkpoints"][0]["mean"]["shield_rate"] == row["shield_rate"]
    assert "shielded % of decisions" in result.stdout
    flown = cli("uav_rl.fly", "map=simple", "heading=0.5", f"checkpoint={run_dir}", "shield=true",
                f"hydra.run.dir={tmp_path / 'fly'}")
    assert flown.returncode == 0, flown.stderr[-2000:]
    path = json.loads((tmp_path / "fly" / "path.json").read_text())
    assert 0 <= path["shielded"] <= path["steps"] and "changed by the shield" in flown.stdout


def test_a_table_of_a_shielded_and_an_unshielded_policy_marks_the_missing_rate(run_dir: Path, tmp_path: Path) -> None:
    # The shielded generalist beside a policy trained without the shield, each flown as trained: only the first
    # has a shield rate (this table raised KeyError before).
    suite = one_map_suite(tmp_path)
    out = tmp_path / "out"
    result = cli("uav_rl.benchmark", f"checkpoint=[generalist_shielded,{run_dir}]", f"suite={suite}", "episodes=2",
                 "planner_episodes=0", f"hydra.run.dir={out}")
    assert result.returncode == 0, result.stderr[-2000:]
    shielded, plain = json.loads((out / "benchmark.json").read_text())["checkpoints"]
    assert "shield_rate" in shielded["maps"][0] and "shield_rate" not in plain["maps"][0]
    (row,) = [line for line in result.stdout.splitlines() if line.startswith("| 00_sparse |")]
    assert row.endswith(" · – |")  # the unshielded policy's cell, last: no rate


@pytest.mark.slow  # ~60 s: three apps inside the refiner (CI runs it in make test-slow)
def test_benchmark_fly_and_evaluate_inside_the_refiner(run_dir: Path, tmp_path: Path) -> None:
    # The tiny policy observes no field: the refiner marches the fixed map's own.
    suite = one_map_suite(tmp_path)
    out = tmp_path / "out"
    result = cli("uav_rl.benchmark", f"checkpoint={run_dir}", f"suite={suite}", "episodes=4", "planner_episodes=0",
                 "refine=true", "refine_slack=0", f"hydra.run.dir={out}")
    assert result.returncode == 0, result.stderr[-2000:]
    report = json.loads((out / "benchmark.json").read_text())
    (row,) = report["checkpoints"][0]["maps"]
    assert report["refine"] is True and report["refine_slack"] == 0 and 0 < row["shield_rate"] <= 1
    flown = cli("uav_rl.fly", "map=simple", "heading=0.5", f"checkpoint={run_dir}", "refine=true",
                f"hydra.run.dir={tmp_path / 'fly'}")
    assert flown.returncode == 0, flown.stderr[-2000:]
    path = json.loads((tmp_path / "fly" / "path.json").read_text())
    assert 0 <= path["shielded"] <= path["steps"] and "changed by the refiner" in flown.stdout
    evaluated = cli("uav_rl.evaluate", f"checkpoint={run_dir}", "eval.episodes=2", "refine=true",
                    f"hydra.run.dir={tmp_path / 'evaluate'}")
    assert evaluated.returncode == 0, evaluated.stderr[-2000:]
    metrics = json.loads((tmp_path / "evaluate" / "evaluation.json").read_text())
    assert metrics["refine_slack"] == 3.0 and "inside the refiner (slack 3 m)" in evaluated.stdout
    for app, args, message in (
            ("uav_rl.fly", ["map=simple", "refine=true", "refine_slack=-1"], "error: refine_slack=-1.0: must be"),
            ("uav_rl.fly", ["map=simple", "refine=true", "shield=false"], "error: shield=False: must be true or null"),
            ("uav_rl.benchmark", [f"suite={suite}", "refine_slack=nan"], "error: refine_slack=nan: must be"),
            ("uav_rl.evaluate", ["env=random", "refine=true"],
             "error: refine=true: map 'random' has no geodesic field")):
        refused = cli(app, f"checkpoint={run_dir}", *args, f"hydra.run.dir={tmp_path / 'bad'}")
        assert refused.returncode == 2, refused.stderr
        lines = refused.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(message), refused.stderr
        assert not (tmp_path / "bad" / "evaluation.json").exists()


class StopAfter:
    """A stand-in for GracefulStop: a signal "arrives" once ``maps`` map boundaries have been read."""

    def __init__(self, maps: int) -> None:
        self.reads, self.maps = 0, maps

    @property
    def received(self) -> int | None:
        self.reads += 1
        return 15 if self.reads > self.maps else None


def three_map_suite(tmp_path: Path) -> Path:
    suite = tmp_path / "suite"
    suite.mkdir()
    for name in ("00_sparse", "01_sparse", "02_sparse"):
        shutil.copy(SUITES_DIR / "heldout" / f"{name}.yaml", suite)
    return suite


@pytest.mark.parametrize("flown", [1, 4])  # stopped inside the first checkpoint (panels kept), and in the second
def test_a_stopped_benchmark_continues_in_its_run_dir_and_ends_as_the_straight_run(tmp_path: Path,
                                                                                   flown: int) -> None:
    from uav_rl import benchmark as app
    from uav_rl.config import BenchmarkConfig
    from uav_rl.interrupt import Interrupted

    cfg = BenchmarkConfig(checkpoint=["generalist_distilled", "generalist"], suite=str(three_map_suite(tmp_path)),
                          episodes=2, planner_episodes=0)
    inputs = app.check_benchmark(cfg)
    straight = app.benchmark(cfg, tmp_path / "straight", inputs)
    run = tmp_path / "run"
    with pytest.raises(Interrupted) as raised:
        app.benchmark(cfg, run, inputs, stop=StopAfter(flown))  # type: ignore[arg-type]
    assert str(raised.value) == (
        f"stopped by signal 15 after {flown} of 6 map flights; kept their rows in {run / 'benchmark.json'} (partial). "
        f"Resume with: python -m uav_rl.benchmark <the same overrides> hydra.run.dir={run}")
    partial = json.loads((run / "benchmark.json").read_text())
    assert partial["partial"] is True and [len(e["maps"]) for e in partial["checkpoints"]] == (
        [1] if flown == 1 else [3, 1])
    assert (run / "benchmark.png").is_file() == (flown > 3)  # drawn once the first checkpoint's maps are flown
    assert partial["checkpoints"][0]["maps"] == straight["checkpoints"][0]["maps"][:len(partial["checkpoints"][0]["maps"])]
    (run / "failed.json").write_text("{}")  # as the app records a stop
    continued = app.benchmark(cfg, run, inputs)
    assert continued == straight
    assert (run / "benchmark.json").read_text() == (tmp_path / "straight" / "benchmark.json").read_text()
    assert (run / "benchmark.png").is_file() and not (run / app.PARTIAL_FILE).exists()
    assert not (run / "failed.json").exists()
    again = app.benchmark(cfg, run, inputs)  # a finished benchmark.json is flown again from the start
    assert again == straight


def test_a_partial_benchmark_is_continued_only_with_its_settings(tmp_path: Path) -> None:
    from uav_rl import benchmark as app
    from uav_rl.config import BenchmarkConfig, ConfigError
    from uav_rl.interrupt import Interrupted

    suite = three_map_suite(tmp_path)
    settings = {"checkpoint": "generalist_distilled", "suite": str(suite), "episodes": 2, "planner_episodes": 0}
    run = tmp_path / "run"
    with pytest.raises(Interrupted):
        app.benchmark(BenchmarkConfig(**settings), run, app.check_benchmark(BenchmarkConfig(**settings)),
                      stop=StopAfter(1))  # type: ignore[arg-type]
    start_over = f"continue it with its overrides, or start over: delete {run / 'benchmark.json'} or give another " \
                 "hydra.run.dir"

    def refused(**changes: object) -> str:
        cfg = BenchmarkConfig(**{**settings, **changes})  # type: ignore[arg-type]
        with pytest.raises(ConfigError) as error:
            app.benchmark(cfg, run, app.check_benchmark(cfg))
        return str(error.value)

    assert refused(episodes=3) == f"episodes=3: differs from the partial benchmark in {run} (episodes=2); {start_over}"
    assert refused(planner_episodes=1).startswith("planner_episodes=1: differs from the partial benchmark")
    assert refused(checkpoint="generalist") == (
        f"checkpoint=['{ckpt_path('generalist')}']: the checkpoints (or their weights) differ from the partial "
        f"benchmark in {run} (checkpoints=['{ckpt_path('generalist_distilled')}']); {start_over}")
    shutil.copy(SUITES_DIR / "heldout" / "03_sparse.yaml", suite)
    assert refused().startswith(f"suite={str(suite)!r}: its map files differ from the partial benchmark in {run} "
                                "(maps=['00_sparse.yaml', '01_sparse.yaml', '02_sparse.yaml'])")
    (suite / "03_sparse.yaml").unlink()
    (run / app.PARTIAL_FILE).unlink()
    assert refused() == (f"{run / 'benchmark.json'}: a partial benchmark whose {app.PARTIAL_FILE} is missing or not "
                         f"this version's (CheckpointError); start over: delete {run / 'benchmark.json'} or give "
                         "another hydra.run.dir")
    assert json.loads((run / "benchmark.json").read_text())["partial"] is True  # refusals keep the rows


def ckpt_path(name: str) -> str:
    from uav_rl.checkpoint import PRETRAINED_DIR

    return str(PRETRAINED_DIR / f"{name}.pt")
