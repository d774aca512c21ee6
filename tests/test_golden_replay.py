"""The golden runs replayed: every app writes what it wrote before the house's second pass, bit for bit.

tests/data/golden_runs.json was recorded by ``python -m tests.golden_runs`` on the commit before the refactor
(the shipped policies flown by fly, evaluate and benchmark, plain and inside the shield or the refiner; the
planner; same-seed training of PPO and FD-PPO, a resume, a distillation). Each case is run again here and its
outputs must match: every JSON value exactly (floats as written) and every checkpoint tensor by its SHA-256.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.golden_runs import CASES, GOLDEN, Case, run_case

RECORDED = json.loads(GOLDEN.read_text())
# Config fields added after the recording (a new field stores its default; the behaviour then): dropped from a
# replayed checkpoint's stored configs before comparing. Nothing else may differ.
ADDED_FIELDS = ("env.geodesic.max_cells",
                *(f"env.disturbance.{knob}" for knob in ("wind", "gust", "range_noise", "dropout", "delay")))


def _without_added_fields(files: dict[str, object]) -> dict[str, object]:
    def kept(key: str) -> bool:
        return not any(key == f"config.{field}" or key.endswith(f".config.{field}") for field in ADDED_FIELDS)

    return {name: {k: v for k, v in content.items() if kept(k)} if name.endswith(".pt") and isinstance(content, dict)
            else content for name, content in files.items()}


def _case(case: Case) -> object:
    return pytest.param(case, id=case.name, marks=[pytest.mark.slow] if case.slow else [])


@pytest.mark.parametrize("case", [_case(c) for c in CASES])
def test_the_app_writes_what_it_wrote_before(case: Case, tmp_path: Path) -> None:
    replayed = _without_added_fields(run_case(case, tmp_path))
    recorded = RECORDED[case.name]
    assert sorted(replayed) == sorted(recorded)  # the same files
    for name, expected in recorded.items():
        assert replayed[name] == expected, f"{case.name}: {name} differs"


def test_a_resumed_run_ends_where_the_uninterrupted_one_does() -> None:
    """Recorded, not replayed: 256 frames then a resume to 512 give train-fdppo-simple's weights bit for bit."""
    whole = RECORDED["train-fdppo-simple"]["run/checkpoints/last.pt"]
    resumed = RECORDED["train-resume"]["second/checkpoints/last.pt"]
    weights = [key for key in whole if key.startswith(("actor.", "critic.", "optimizer."))]
    assert weights and all(whole[key] == resumed[key] for key in weights)
