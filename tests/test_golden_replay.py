"""The golden runs replayed: every app writes what it wrote before the house's second pass, bit for bit.

tests/data/golden_runs.json was recorded by ``python -m tests.golden_runs`` on the commit before the refactor
(the shipped policies flown by fly, evaluate and benchmark, plain and inside the shield or the refiner; the
planner; same-seed training of PPO and FD-PPO, a resume, a distillation). Each case is run again here and its
outputs must match: every JSON value exactly (floats as written) and every checkpoint tensor by its SHA-256.

One exception, by intent (issue #35): ``path_length`` now means the length flown up to the goal circle's edge,
not whole decisions x speed x dt, so it and what is computed from it (``path_length_std``, the path ratios,
``spl``) are left out of the comparison, as are the keys added with it (:data:`NEW_KEYS`: the whole-decision
length, the clearances, the env's new entries). That the flights themselves are unchanged is then proven by
the same test: wherever a ``path_length`` was recorded, the
replayed ``decision_path_length`` beside it equals it exactly. (A checkpoint's tensors named ``path_length`` are
the env's whole-decision count, unchanged, and are compared as before.)
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.golden_runs import CASES, GOLDEN, Case, run_case
from uav_rl.evaluation import CLEARANCE_KEYS

RECORDED = json.loads(GOLDEN.read_text())
# Config fields added after the recording (a new field stores its default; the behaviour then): dropped from a
# replayed checkpoint's stored configs before comparing. Nothing else may differ.
ADDED_FIELDS = ("env.geodesic.max_cells", "env.uav_radius", "env.map_knowledge", "eval.background", "shield_drift",
                "env.observe_drift",
                *(f"env.disturbance.{knob}" for knob in ("wind", "wind_low", "gust", "range_noise", "dropout", "delay")),
                *(f"env.sensing.{knob}" for knob in ("prior", "prior_max", "rays", "range", "resolution", "refresh",
                                                     "refresh_slack")))
ADDED_DISTIL_FIELDS = {"distil.shield_margin", "config.shield_margin"}
"""The distillation's setting added after the recording (the teacher's margin, issue #35): in a distilled
checkpoint's ``distil`` record and in distil.json's ``config``."""
CHANGED_MEANING = ("path_length", "path_length_std", "path_ratio_lower_bound", "path_ratio_planner", "spl",
                   "expansions")
"""Metrics whose meaning issue #35 changed (the flown length): not compared (their tensors, the env's, are).
``expansions``: hybrid A* now ranks a goal node by its flown length, so it may stop sooner (plan-simple: the same
path and yaw rates after 1206 expansions instead of 1302)."""
NEW_KEYS = ("decision_path_length", *CLEARANCE_KEYS, "static_clearance", "patrol_clearance", "flown_path_length",
            "decision_time_ms", "discovered", "static_separation", "layout", "runtime")
"""Keys added after the recording by issues #33 and #35 (and summary.json's ``layout``, issue #34; path.json's
``runtime``, issue #36), wherever they appear."""


def _without_added_fields(files: dict[str, object]) -> dict[str, object]:
    def kept(key: str) -> bool:
        return not any(key == f"config.{field}" or key.endswith(f".config.{field}") for field in ADDED_FIELDS)

    return {name: {k: v for k, v in content.items() if kept(k)} if name.endswith(".pt") and isinstance(content, dict)
            else content for name, content in files.items()}


def _case(case: Case) -> object:
    return pytest.param(case, id=case.name, marks=[pytest.mark.slow] if case.slow else [])


def _flat(value: object, prefix: str = "") -> dict[str, object]:
    """A file's record as dotted keys (a checkpoint's record is flat already; JSON is flattened the same way)."""
    if isinstance(value, dict):
        return {k: v for key, item in value.items() for k, v in _flat(item, f"{prefix}.{key}" if prefix else key).items()}
    if isinstance(value, list) and any(isinstance(item, (dict, list)) for item in value):
        return {k: v for i, item in enumerate(value) for k, v in _flat(item, f"{prefix}[{i}]").items()}
    return {prefix: value}


def _leaf(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def _is_tensor(value: object) -> bool:
    return isinstance(value, str) and value.startswith("torch.")  # a checkpoint tensor's hash


def _compared(record: dict[str, object]) -> dict[str, object]:
    """The keys compared: all but :data:`NEW_KEYS` and the metrics of :data:`CHANGED_MEANING`."""
    return {key: value for key, value in record.items() if not set(key.split(".")) & set(NEW_KEYS)
            and not (_leaf(key) in CHANGED_MEANING and not _is_tensor(value))}


@pytest.mark.parametrize("case", [_case(c) for c in CASES])
def test_the_app_writes_what_it_wrote_before(case: Case, tmp_path: Path) -> None:
    replayed = _without_added_fields(run_case(case, tmp_path))
    recorded = RECORDED[case.name]
    assert sorted(replayed) == sorted(recorded)  # the same files
    for name, expected in recorded.items():
        mine, theirs = _flat(replayed[name]), _flat(expected)
        if case.name.startswith("distil"):
            mine = {key: value for key, value in mine.items() if key not in ADDED_DISTIL_FIELDS}
        assert _compared(mine) == _compared(theirs), f"{case.name}: {name} differs"
        # The flights are the recorded ones: the whole-decision length is what path_length was.
        for key, value in theirs.items():
            if _leaf(key) == "path_length" and not _is_tensor(value):
                beside = key[: -len("path_length")] + "decision_path_length"
                assert mine.get(beside) == value, f"{case.name}: {name}: {beside}={mine.get(beside)} != {value}"


def test_a_resumed_run_ends_where_the_uninterrupted_one_does() -> None:
    """Recorded, not replayed: 256 frames then a resume to 512 give train-fdppo-simple's weights bit for bit."""
    whole = RECORDED["train-fdppo-simple"]["run/checkpoints/last.pt"]
    resumed = RECORDED["train-resume"]["second/checkpoints/last.pt"]
    weights = [key for key in whole if key.startswith(("actor.", "critic.", "optimizer."))]
    assert weights and all(whole[key] == resumed[key] for key in weights)
