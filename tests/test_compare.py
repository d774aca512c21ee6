"""uav_rl.compare: grouping by overrides, bootstrap CIs, IQM, the markdown table and the figure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from uav_rl import compare


def write_run(root: Path, name: str, *, seed: int, success: float, overrides: list[str], target: int | None) -> None:
    run = root / name
    (run / ".hydra").mkdir(parents=True)
    (run / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([*overrides, f"seed={seed}"]))
    summary = {"algo": "fdppo" if "algo=fdppo" in overrides else "ppo", "env": "mixed", "seed": seed,
               "frames": 1000, "wall_time_s": 10.0 + seed, "success_rate": success, "collision_rate": 1 - success,
               "out_of_bounds_rate": 0.0, "timeout_rate": 0.0, "average_reward": 20.0 + seed,
               "path_length": 400.0 + seed, "episodes": 200, "frames_to_target": target}
    (run / "summary.json").write_text(json.dumps(summary))
    (run / "evaluations.json").write_text(json.dumps({"evaluations": [
        {"frames": 500, "success_rate": success / 2, "average_reward": 0.0},
        {"frames": 1000, "success_rate": success, "average_reward": 20.0 + seed},
    ]}))


def test_iqm_by_hand() -> None:
    assert compare.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    # n = 5: the quartile range [1.25, 3.75] weighs 2, 3, 4 by 0.75, 1, 0.75.
    assert compare.iqm(np.array([5, 1, 4, 2, 3])) == pytest.approx((2 * 0.75 + 3 + 4 * 0.75) / 2.5)


def test_bootstrap_ci_brackets_the_mean_and_collapses_for_constants() -> None:
    assert compare.bootstrap_ci(np.array([3.0, 3.0, 3.0])) == (3.0, 3.0)
    low, high = compare.bootstrap_ci(np.array([0.0, 10.0, 20.0, 30.0]))
    assert 0.0 <= low < 15.0 < high <= 30.0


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
