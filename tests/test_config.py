"""Bad input is validated before anything runs: one line naming field, value and what is allowed; exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import torchrl_fd
from tests.helpers import CONF, ROOT, make_config
from uav_rl.config import ConfigError, register_configs
from uav_rl.config import algo as algo_config

_ = CONF
register_configs()  # make_config composes from the schemas (the apps store them as they are imported)

RULES = [
    ("algo.fd.k=1.0", "algo.fd.k"),
    ("algo.fd.k=0.5", "algo.fd.k"),
    ("algo.fd.num_segments=0", "algo.fd.num_segments"),
    ("algo.fd.weights=[1,2,3]", "algo.fd.weights"),
    ("algo.fd.weights=[1,2,3,4,5,-1]", "algo.fd.weights"),
    ("algo.fd.weights=bogus", "algo.fd.weights"),
    ("algo.gamma=0", "algo.gamma"),
    ("algo.gamma=1.5", "algo.gamma"),
    ("algo.lmbda=-0.1", "algo.lmbda"),
    ("algo.lmbda=1.1", "algo.lmbda"),
    ("algo.lr_actor=0", "algo.lr_actor"),
    ("algo.lr_critic=-1e-3", "algo.lr_critic"),
    ("env.num_envs=0", "env.num_envs"),
    ("total_frames=0", "total_frames"),
    ("algo.fd.critic_heads=both", "algo.fd.critic_heads"),
    ("algo.critic_loss=l3", "algo.critic_loss"),
    ("algo.adam_eps=0", "algo.adam_eps"),
    ("algo.name=ppo", "algo.name"),
    ("algo.minibatch_size=100000", "algo.minibatch_size"),
    ("shield_penalty=-1", "shield_penalty"),
    ("shield=true shield_penalty=1", "shield_penalty"),
]


@pytest.mark.parametrize(("override", "field"), [*RULES, ("env=random env.compile=true", "env.compile")])
def test_each_rule_names_the_field(override: str, field: str) -> None:
    with pytest.raises(ConfigError) as error:
        make_config(*override.split())  # the dataclasses validate themselves as they are built
    message = str(error.value)
    assert message.startswith(f"{field}=")
    assert "must be" in message


def test_valid_defaults_pass() -> None:
    assert make_config().algo.name == "fdppo"
    assert make_config("algo=ppo", "env=dense").env.map == "dense"
    assert make_config("algo.fd.weights=[1,1,2,2,4,4]").algo.fd.weights == [1, 1, 2, 2, 4, 4]
    assert make_config("algo.fd.weights=SQRT").algo.fd.weights == "SQRT"


def run_cli(*overrides: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uav_rl.train", "logger=none", "progress=false", *overrides,
         f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("algo.fd.k=1", "algo.fd.k=1.0: must be a finite number > 1"),
        ("env.map=nowhere.yaml", "map='nowhere.yaml': file not found"),
        ("env.speed=-3", "speed=-3.0: must be a finite number > 0"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(override: str, expected: str, tmp_path: Path) -> None:
    result = run_cli(override, tmp_path=tmp_path)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [f"error: {expected}"], result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("override", ["algo.kk=2", "+algo.kk=2"])
def test_cli_unknown_key_is_one_line_naming_the_close_fields(override: str, tmp_path: Path) -> None:
    result = run_cli(override, tmp_path=tmp_path)  # Hydra's refusal and a +key Hydra let in read the same
    assert result.returncode == 2
    assert result.stderr == ("error: algo.kk: not a field of algo (its fields: action_std_decay, "
                             "action_std_decay_frames, action_std_init, action_std_min, activation, adam_eps, anneal_lr, "
                             "clip_epsilon, compile, critic_coeff, critic_loss, entropy_coeff, epochs, fd, "
                             "frames_per_batch, gamma, hidden_sizes, lmbda, lr_actor, lr_critic, max_grad_norm, "
                             "minibatch_size, name, normalize_advantage, policy, value_norm)\n")
    assert not (tmp_path / "run").exists()


def test_the_short_paths_preset_is_the_measured_recipe() -> None:
    # docs/studies/path-optimality.md, stage paper_paths_length: these overrides flew 458.7 m on dense (1.223x A*).
    preset = make_config("env=dense", "experiment=short_paths")
    overrides = make_config("env=dense", "env.observation=sensor_geodesic", "env.reward.shaping=geodesic",
                            "env.reward.step_cost=-1", "total_frames=200000")
    assert preset == overrides


def test_a_refused_command_leaves_no_outputs_folder(tmp_path: Path) -> None:
    # Hydra makes outputs/DATE/TIME_app before the app runs; refused input removes all three when they are empty.
    (tmp_path / "outputs" / "keep").mkdir(parents=True)
    done = subprocess.run([sys.executable, "-m", "uav_rl.fly", "map=random"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 2 and done.stderr.startswith("error: map='random'")
    assert sorted(p.name for p in (tmp_path / "outputs").iterdir()) == ["keep"]  # another run's folder stays
    (tmp_path / "outputs" / "keep").rmdir()
    subprocess.run([sys.executable, "-m", "uav_rl.fly", "map=random"], cwd=tmp_path, capture_output=True, timeout=300)
    assert not (tmp_path / "outputs").exists()


def test_the_fd_choices_are_torchrl_fds() -> None:
    # The config spells them itself so that reading a config imports no torchrl_fd (start-up cost, issue #36).
    assert algo_config.CRITIC_HEADS == torchrl_fd.CRITIC_MODES
    assert algo_config.WEIGHT_SCHEMES == torchrl_fd.WEIGHT_SCHEMES
