"""uav_rl.compare and uav_rl.statistics: grouping by overrides, rliable's interval estimates, IQM, P(X > Y), tables, figures."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import yaml
from rliable import metrics

from uav_rl import compare, statistics

REPS = 300
"""Bootstrap resamples where a test checks the estimates, not the intervals' width (with the default 2,000 these
tests were among the slowest of the suite)."""


def write_run(root: Path, name: str, *, seed: int, success: float, overrides: list[str], target: int | None,
              env: str = "mixed") -> None:
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([*overrides, f"seed={seed}"]))
    summary = {"algo": "fdppo" if "algo=fdppo" in overrides else "ppo", "env": env, "seed": seed,
               "frames": 1000, "wall_time_s": 10.0 + seed, "success_rate": success, "collision_rate": 1 - success,
               "out_of_bounds_rate": 0.0, "timeout_rate": 0.0, "average_reward": 20.0 + seed,
               "path_length": 400.0 + seed, "episodes": 200, "frames_to_target": target}
    (run / "summary.json").write_text(json.dumps(summary))
    (run / "evaluations.json").write_text(json.dumps({"evaluations": [
        {"frames": 500, "success_rate": success / 2, "average_reward": 0.0},
        {"frames": 1000, "success_rate": success, "average_reward": 20.0 + seed},
    ]}))


def test_iqm_and_mean_by_hand() -> None:
    # 8 runs: the middle 50 % are 50, 60, 70, 80 -> IQM 65; the mean is 460 / 8.
    scores = statistics.score_matrix([100, 0, 70, 10, 90, 50, 80, 60])
    estimates = statistics.interval_estimates(scores, {"iqm": metrics.aggregate_iqm, "mean": metrics.aggregate_mean})
    assert estimates["iqm"][0] == pytest.approx(65.0)
    assert estimates["mean"][0] == pytest.approx(57.5)
    # rliable's IQM is scipy's 25 % trimmed mean: int(n / 4) runs dropped at each end.
    iqm = {"iqm": metrics.aggregate_iqm}
    assert statistics.interval_estimates(statistics.score_matrix([40, 10, 30, 20]), iqm)["iqm"][0] == pytest.approx(25.0)
    # n = 5: sorted 1, 2, 4, 5, 30 -> mean of 2, 4, 5; the outlier 30 does not count.
    assert statistics.interval_estimates(statistics.score_matrix([5, 1, 4, 2, 30]), iqm)["iqm"][0] == pytest.approx(11 / 3)


def test_rows_carry_the_iqm_and_its_interval(tmp_path: Path) -> None:
    for seed, success in enumerate([1.0, 0.0, 0.7, 0.1, 0.9, 0.5, 0.8, 0.6]):
        write_run(tmp_path, f"r{seed}", seed=seed, success=success, overrides=["algo=ppo"], target=None)
    (row,) = compare.group_rows(compare.find_runs([tmp_path]), reps=500)
    assert row["success_iqm"] == pytest.approx(65.0) and row["success_mean"] == pytest.approx(57.5)
    for point, (low, high) in ((row["success_iqm"], row["success_iqm_ci"]), (row["success_mean"], row["success_ci"])):
        assert 0.0 <= low < point < high <= 100.0
    assert row["average_reward"] == pytest.approx(23.5)  # 20 + the mean seed 3.5
    assert row["reward_ci"][0] < row["average_reward"] < row["reward_ci"][1]


def test_interval_brackets_the_estimate_and_collapses_for_constants() -> None:
    mean = {"mean": metrics.aggregate_mean}
    assert statistics.interval_estimates(statistics.score_matrix([3.0, 3.0, 3.0]), mean)["mean"] == (3.0, (3.0, 3.0))
    point, (low, high) = statistics.interval_estimates(statistics.score_matrix([0.0, 10.0, 20.0, 30.0]), mean)["mean"]
    assert 0.0 <= low < point == 15.0 < high <= 30.0
    # One run: every resample is that run.
    assert statistics.interval_estimates(statistics.score_matrix([7.0]), mean)["mean"] == (7.0, (7.0, 7.0))


def test_intervals_are_deterministic_and_leave_the_global_rng_alone() -> None:
    scores = statistics.score_matrix([12.0, 97.0, 33.0, 41.0, 58.0, 5.0, 76.0, 64.0])
    aggregates = {"iqm": metrics.aggregate_iqm, "mean": metrics.aggregate_mean}
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    first = statistics.interval_estimates(scores, aggregates)
    assert np.array_equal(np.random.get_state()[1], before)  # the caller's stream is restored
    np.random.seed(999)  # another global state: the result must not depend on it
    assert statistics.interval_estimates(scores, aggregates) == first
    # The seed is what fixes it: another seed draws other resamples.
    assert statistics.interval_estimates(scores, aggregates, seed=1) != first
    for point, (low, high) in first.values():
        assert low <= point <= high and low < high


def _improvement_runs(tmp_path: Path, fdppo: list[float], ppo: list[float], env: str = "mixed") -> list[compare.Run]:
    for algo, successes in (("fdppo", fdppo), ("ppo", ppo)):
        for seed, success in enumerate(successes):
            write_run(tmp_path, f"{algo}_{env}_{seed}", seed=seed, success=success, overrides=[f"algo={algo}"],
                      target=None, env=env)
    return compare.find_runs([tmp_path])


def test_probability_of_improvement_by_hand(tmp_path: Path) -> None:
    runs = _improvement_runs(tmp_path / "beats", [0.9, 0.95, 1.0], [0.5, 0.6, 0.8, 0.85])
    better = compare.group_probability_of_improvement(runs, "fdppo on mixed", "ppo on mixed", reps=REPS)
    assert (better.probability, better.ci, better.x_runs, better.y_runs) == (1.0, (1.0, 1.0), 3, 4)
    worse = compare.group_probability_of_improvement(runs, "ppo on mixed", "fdppo on mixed", reps=REPS)
    assert (worse.probability, worse.ci) == (0.0, (0.0, 0.0))
    same = _improvement_runs(tmp_path / "same", [0.5, 0.7, 0.9], [0.5, 0.7, 0.9])
    assert compare.group_probability_of_improvement(same, "fdppo on mixed", "ppo on mixed", reps=REPS).probability == 0.5
    # Pairs (x, y): 30 beats 20 twice, 40 beats 20 twice, 10 beats neither -> 4 of 6; ties count 1/2.
    mixed = _improvement_runs(tmp_path / "mixed", [0.3, 0.4, 0.1], [0.2, 0.2])
    estimate = compare.group_probability_of_improvement(mixed, "fdppo on mixed", "ppo on mixed", reps=REPS)
    assert estimate.probability == pytest.approx(4 / 6)
    assert estimate.ci[0] <= 4 / 6 <= estimate.ci[1] and estimate.ci[0] < estimate.ci[1]
    ties = _improvement_runs(tmp_path / "ties", [0.2, 0.3], [0.2, 0.2])  # (1/2 + 1/2 + 1 + 1) / 4
    assert compare.group_probability_of_improvement(ties, "fdppo on mixed", "ppo on mixed", reps=REPS).probability == 0.75
    with pytest.raises(KeyError, match="no runs in group"):
        compare.group_probability_of_improvement(runs, "fdppo on mixed", "ppo on dense")


def test_cli_prints_the_probability_of_improvement_per_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _improvement_runs(tmp_path, [0.9, 1.0, 0.95], [0.5, 0.6, 0.7], env="mixed")
    _improvement_runs(tmp_path, [0.4, 0.5], [0.4, 0.5], env="dense")
    assert compare.main([str(tmp_path), "--reps", str(REPS)]) == 0
    out = capsys.readouterr().out
    assert "P(fdppo > ppo) per map" in out
    assert "| mixed | fdppo on mixed | ppo on mixed | 3 / 3 | 1.00 [1.00, 1.00] |" in out
    assert "| dense | fdppo on dense | ppo on dense | 2 / 2 | 0.50 [" in out
    assert "stratified-bootstrap" in out.splitlines()[0]  # the group table's header says which CI
    # The tables are the same on a second invocation.
    assert compare.main([str(tmp_path), "--reps", str(REPS)]) == 0
    assert capsys.readouterr().out == out
    # Reversed, and a pair that is not in the runs prints no improvement table.
    assert compare.main([str(tmp_path), "--improvement", "ppo", "fdppo", "--reps", "200"]) == 0
    assert "| mixed | ppo on mixed | fdppo on mixed | 3 / 3 | 0.00 [0.00, 0.00] |" in capsys.readouterr().out
    assert compare.main([str(tmp_path), "--improvement", "sac", "ppo", "--reps", "200"]) == 0
    assert "P(sac > ppo)" not in capsys.readouterr().out


def test_profile_writes_a_png_of_the_asked_size(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _improvement_runs(tmp_path / "runs", [0.9, 1.0, 0.95], [0.5, 0.6, 0.7])
    profile = tmp_path / "profile.png"
    assert compare.main([str(tmp_path / "runs"), "--profile", str(profile), "--profile-size", "777x333",
                         "--reps", str(REPS)]) == 0
    assert f"wrote {profile}" in capsys.readouterr().out
    pixels = matplotlib.image.imread(profile)
    assert pixels.shape[:2] == (333, 777)
    assert pixels[..., :3].var() > 0  # not blank
    compare.write_profile(compare.find_runs([tmp_path / "runs"]), profile, size_px=(640, 480), reps=REPS)
    assert matplotlib.image.imread(profile).shape[:2] == (480, 640)


def test_performance_profile_is_the_score_distribution_by_hand(tmp_path: Path) -> None:
    runs = _improvement_runs(tmp_path, [0.1, 0.5, 0.9], [0.6, 0.6])
    profiles = compare.performance_profiles(runs, reps=200)
    profile, band = profiles["fdppo on mixed"]
    # Runs at 10, 50, 90 %: above tau = 0 all three, above 30 two, above 89 one, above 90 none (strictly).
    at = {tau: i for i, tau in enumerate(statistics.PROFILE_THRESHOLDS)}
    assert [profile[at[tau]] for tau in (0, 30, 89, 90, 100)] == pytest.approx([1, 2 / 3, 1 / 3, 0, 0])
    assert band.shape == (2, len(statistics.PROFILE_THRESHOLDS))
    assert np.all(band[0] <= profile) and np.all(profile <= band[1])
    # Both runs at 60 %: a step from 1 to 0 at tau = 60, with no uncertainty.
    ppo_profile, ppo_band = profiles["ppo on mixed"]
    expected = (statistics.PROFILE_THRESHOLDS < 60).astype(float)
    assert np.array_equal(ppo_profile, expected) and np.array_equal(ppo_band, [expected, expected])


@pytest.mark.parametrize("size", ["wide", "900x", "479x600", "900x319"])
def test_bad_profile_size_is_a_usage_error(tmp_path: Path, size: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        compare.main([str(tmp_path), "--profile-size", size])
    assert "--profile-size" in capsys.readouterr().err


def test_groups_by_overrides_other_than_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for seed, success in enumerate([1.0, 0.9, 0.8]):
        write_run(tmp_path, f"a{seed}", seed=seed, success=success, overrides=["algo=ppo", "logger=csv"], target=100)
    for seed in range(2):
        write_run(tmp_path, f"b{seed}", seed=seed, success=1.0, overrides=["algo=fdppo", "algo.k=3"],
                  target=None if seed else 50)
    rows = {row["group"]: row for row in compare.group_rows(compare.find_runs([tmp_path]))}
    assert set(rows) == {"ppo on mixed", "fdppo on mixed (algo.k=3)"}
    ppo = rows["ppo on mixed"]
    assert ppo["seeds"] == [0, 1, 2]
    assert ppo["success_mean"] == pytest.approx(90.0)
    assert ppo["frames_to_target_median"] == 100
    fdppo = rows["fdppo on mixed (algo.k=3)"]
    assert fdppo["reached_target"] == "1/2" and fdppo["frames_to_target_median"] is None

    plot = tmp_path / "curves.png"
    assert compare.main([str(tmp_path), "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert "| ppo on mixed | 3 | 90.0 [" in out
    assert plot.stat().st_size > 1000


def test_missing_dir_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert compare.main([str(tmp_path / "nope")]) == 2
    assert "no such directory" in capsys.readouterr().err


def test_presets_with_the_same_algo_name_stay_apart(tmp_path: Path) -> None:
    write_run(tmp_path, "a", seed=0, success=1.0, overrides=["algo=ppo"], target=1)
    write_run(tmp_path, "b", seed=0, success=0.5, overrides=["algo=ppo_paper"], target=None)
    groups = {row["group"] for row in compare.group_rows(compare.find_runs([tmp_path]))}
    assert groups == {"ppo on mixed", "ppo on mixed (algo=ppo_paper)"}


def write_job(root: Path, name: str, overrides: list[str], *, app: str = "train", failed: dict | None = None) -> None:
    """A Hydra job dir without a summary: ``.hydra/`` of ``app``, and ``failed.json`` if given."""
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    (run / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump({"hydra": {"job": {"name": app}}}))
    if failed is not None:
        (run / "failed.json").write_text(json.dumps(failed))


def test_unfinished_jobs_are_listed_after_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_run(tmp_path, "0", seed=0, success=1.0, overrides=["algo=ppo"], target=500)
    write_job(tmp_path, "1", ["algo=ppo", "seed=1"], failed={"exit_code": 1, "error": "non-finite loss | at 512"})
    write_job(tmp_path, "2", ["algo=ppo", "seed=2"])  # running, or killed
    write_job(tmp_path, "3", ["checkpoint=x"], app="evaluate")  # not a training run: not listed
    unfinished = compare.find_unfinished([tmp_path])
    assert [(u.path.name, u.exit_code, u.error) for u in unfinished] == [
        ("1", 1, "non-finite loss | at 512"), ("2", None, None)]
    assert compare.main([str(tmp_path)]) == 0
    table, tail = capsys.readouterr().out.split("Unfinished jobs: 1 failed, 1 without a result (still running, or killed)")
    assert "| ppo on mixed | 1 |" in table
    assert "| 1 | algo=ppo seed=1 | 1 | non-finite loss \\| at 512 |" in tail
    assert "| 2 | algo=ppo seed=2 | – | no summary.json or failed.json |" in tail


def test_a_sweep_where_every_job_failed_lists_them_and_exits_2(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    write_job(tmp_path, "0", ["seed=0"], failed={"exit_code": 2, "error": "env.dt=-1: must be > 0"})
    assert compare.main([str(tmp_path)]) == 2
    out, err = capsys.readouterr()
    assert "| 0 | seed=0 | 2 | env.dt=-1: must be > 0 |" in out
    assert err == f"error: no summary.json under {tmp_path}\n"
