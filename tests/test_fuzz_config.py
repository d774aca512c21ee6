"""Bad input: every invalid override or map file is refused with a first line naming field, value and rule.

The tables of bad values and their refusals, written out by hand, are in tests/fuzz_cases.py;
tests/test_fuzz_cli.py fuzzes the same values through the command line (exit code, stderr, run dir).
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzz_cases import CASES, INVALID, MAP_ERRORS, MAP_FILES, RANGE, WRONG_TYPE
from tests.helpers import make_config
from uav_rl.env.maps import MapError
from uav_rl.train import check_train


def first_line(error: BaseException) -> str:
    return str(error).splitlines()[0]


def expected_refusal(key: str, value: str) -> tuple[type[Exception], str, str | None]:
    """The error type, its first line and (for Hydra's type errors) its cause's first line."""
    if value in WRONG_TYPE.get(key, {}):
        return ConfigCompositionException, f"Error merging override {key}={value}", WRONG_TYPE[key][value]
    kind, lines = RANGE[key]
    return kind, lines[value], None


@pytest.mark.parametrize(("key", "value"), CASES)
def test_invalid_override_names_field_value_and_rule(key: str, value: str) -> None:
    kind, line, cause = expected_refusal(key, value)
    with pytest.raises(kind) as error:
        check_train(make_config(f"{key}={value}"))
    assert first_line(error.value) == line
    if cause is not None:
        assert first_line(error.value.__cause__) == cause


@pytest.mark.slow  # ~20 s: 40 composed configs (the default suite keeps its 10 minutes; CI runs it in make test-slow)
@settings(max_examples=40, deadline=None, derandomize=True)
@given(keys=st.lists(st.sampled_from(sorted(INVALID)), min_size=2, max_size=3, unique=True), data=st.data())
def test_several_invalid_overrides_are_refused_naming_one_of_them(keys: list[str], data: st.DataObject) -> None:
    overrides = {key: data.draw(INVALID[key], label=key) for key in keys}
    expected = [expected_refusal(key, value)[:2] for key, value in overrides.items()]
    with pytest.raises(tuple(kind for kind, _ in expected)) as error:
        check_train(make_config(*(f"{key}={value}" for key, value in overrides.items())))
    # Whichever check runs first refuses the config; its line is the one that override alone would get.
    assert any(isinstance(error.value, kind) and first_line(error.value) == line for kind, line in expected), (
        overrides, first_line(error.value))


@pytest.mark.parametrize("text", MAP_FILES)
def test_invalid_map_file_names_the_problem(text: str, tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text(text)
    with pytest.raises(MapError) as error:
        check_train(make_config(f"env.map={path}"))
    assert first_line(error.value) == MAP_ERRORS[text].format(path=path)
