"""Fuzzed bad input: every invalid override or map file is refused by validation with one clear message."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra.errors import HydraException
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from omegaconf.errors import OmegaConfBaseException

from tests.test_train import make_config
from uav_rl.cli import _check_train
from uav_rl.config import ConfigError
from uav_rl.env.maps import MapError

# (override key, invalid values): wrong ranges and wrong types.
INVALID = {
    "algo.k": st.sampled_from(["1", "0.5", "-2", "nan", "inf", "abc"]),
    "algo.num_segments": st.sampled_from(["0", "-3", "1.5", "x"]),
    "algo.gamma": st.sampled_from(["0", "-0.1", "1.01", "nan", "g"]),
    "algo.lmbda": st.sampled_from(["-0.01", "1.5", "nan"]),
    "algo.lr_actor": st.sampled_from(["0", "-1e-3", "nan", "inf"]),
    "algo.lr_critic": st.sampled_from(["0", "-1", "inf"]),
    "algo.weights": st.sampled_from(["[1,2]", "[1,1,1,1,1,-1]", "[1,1,1,1,1,nan]", "bogus"]),
    "algo.critic": st.sampled_from(["both", "none", "1"]),
    "env.num_envs": st.sampled_from(["0", "-4", "two"]),
    "total_frames": st.sampled_from(["0", "-10", "1e9x"]),
    "env.speed": st.sampled_from(["0", "-15", "nan"]),
    "env.integrator": st.sampled_from(["euler", "RK4", ""]),
    "env.observation": st.sampled_from(["pixels", ""]),
    "env.max_steps": st.sampled_from(["0", "-1", "true"]),
    "env.map": st.sampled_from(["nowhere", "nowhere.yaml", "/dev/null/x.yaml"]),
    "env.random.num_circles": st.sampled_from(["[5,2]", "[-1,3]"]),
}
# Wrong types fail while Hydra composes (its own message); wrong ranges fail in our validation.
ERRORS = (ConfigError, MapError, ValueError, OmegaConfBaseException, HydraException)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(sorted(INVALID)), data=st.data())
def test_invalid_override_is_refused_with_one_line(key: str, data: st.DataObject) -> None:
    value = data.draw(INVALID[key])
    with pytest.raises(ERRORS) as error:
        _check_train(make_config(f"{key}={value}"))
    message = str(error.value).strip()
    assert message and "Traceback" not in message


MAP_FILES = [
    "start: [0, 0\n",  # broken YAML
    "- just\n- a list\n",  # not a mapping
    "goal: [250, 250]\ncircles: [[0, 0, 5]]\n",  # start inside an obstacle
    "goal: [5000, 0]\n",  # goal outside the bounds
    "circles: [[10, 10, -3]]\n",  # non-positive radius
    "rectangles: [[50, 50, 40, 60]]\n",  # x_min >= x_max
    "goal: [250, 250]\nwalls: []\n",  # unknown key
    "goal: [1, 1]\n",  # start inside the goal circle
]


@pytest.mark.parametrize("text", MAP_FILES)
def test_invalid_map_file_names_the_problem(text: str, tmp_path: Path) -> None:
    path = tmp_path / "map.yaml"
    path.write_text(text)
    with pytest.raises(MapError) as error:
        _check_train(make_config(f"env.map={path}"))
    assert str(error.value).startswith("map")
