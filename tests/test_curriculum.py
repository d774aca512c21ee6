"""``env.curriculum``: random maps whose obstacle counts rise with the training success."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import torch

from tests.helpers import TINY, make_config
from uav_rl import build
from uav_rl.env import UAVEnv
from uav_rl.env.config import RandomMapConfig
from uav_rl.env.generator import count_range, random_layouts
from uav_rl.env.maps import PAD_THRESHOLD
from uav_rl.train import train

RANGES = RandomMapConfig(num_circles=(0, 12), num_rectangles=(1, 5), num_structures=(0, 2),
                         goal_angle=(0.0, 6.283185307179586), goal_distance=(250.0, 450.0))
SENSOR = {"observation": "sensor", "random": {"batch": 16}}


def _random_policy(env: UAVEnv, td, generator: torch.Generator):
    td["action"] = (torch.rand(env.num_envs, 1, generator=generator) * 2 - 1) * env.config.omega_max
    return td


def _fly(env: UAVEnv, steps: int, seed: int = 0) -> list:
    generator, td, outputs = torch.Generator().manual_seed(seed), env.reset(), []
    for _ in range(steps):
        step, td = env.step_and_maybe_reset(_random_policy(env, td, generator))
        outputs.append(step["next"].exclude("world").clone())
    return outputs


@pytest.mark.parametrize(("counts", "level", "expected"), [
    ((0, 12), 1.0, (0, 12)), ((0, 12), 0.25, (0, 3)), ((0, 2), 0.25, (0, 1)), ((4, 10), 0.5, (4, 7)),
    ((1, 5), 0.25, (1, 2)), ((3, 3), 0.25, (3, 3)),
])
def test_a_level_narrows_each_count_range_from_its_low_end(counts, level, expected) -> None:
    assert count_range(counts, level) == expected


def test_layouts_at_a_level_hold_at_most_its_counts_in_the_full_ranges_slots() -> None:
    full = random_layouts(64, RANGES, generator=torch.Generator().manual_seed(5))
    same = random_layouts(64, RANGES, generator=torch.Generator().manual_seed(5), level=1.0)
    for name in ("goal", "circles", "rectangles"):
        assert torch.equal(getattr(full, name), getattr(same, name)), name

    easy = random_layouts(64, RANGES, generator=torch.Generator().manual_seed(5), level=0.25)
    assert easy.circles.shape == full.circles.shape and easy.rectangles.shape == full.rectangles.shape
    circles = (easy.circles[..., 2] > 0).sum(-1)
    free_boxes = (easy.rectangles[:, :5, 0] < PAD_THRESHOLD).sum(-1)  # the first 5 slots: the free boxes
    walls = (easy.rectangles[:, 5:, 0] < PAD_THRESHOLD).sum(-1)  # 3 walls a structure
    assert circles.max() <= 3 and free_boxes.max() <= 2 and walls.max() <= 3
    assert (full.circles[..., 2] > 0).sum(-1).max() > 3  # the full ranges do go beyond


def test_the_level_rises_by_steps_when_training_succeeds_and_not_otherwise() -> None:
    # success=0: every window of 8 ended episodes raises the level; random actions crash within ~30 steps.
    rising = UAVEnv("random", 8, seed=0, curriculum={"enabled": True, "episodes": 8, "success": 0.0}, **SENSOR)
    levels = {rising.curriculum_level}
    generator, td = torch.Generator().manual_seed(0), rising.reset()
    for _ in range(400):
        _, td = rising.step_and_maybe_reset(_random_policy(rising, td, generator))
        levels.add(rising.curriculum_level)
    assert sorted(levels) == [0.25, 0.5, 0.75, 1.0]

    # success=1: random flights never all succeed, so the level stays where it started, and so do the counts.
    held = UAVEnv("random", 8, seed=0, curriculum={"enabled": True, "episodes": 8, "success": 1.0, "start": 0.25},
                  **SENSOR)
    _fly(held, 200)
    assert held.curriculum_level == 0.25
    pool = held.layout_source._pool
    assert pool is not None and ((pool["circles"][..., 2] > 0).sum(-1) <= count_range((4, 10), 0.25)[1]).all()


def test_without_a_curriculum_or_at_level_one_the_episodes_are_the_same() -> None:
    plain = _fly(UAVEnv("random", 6, seed=3, **SENSOR), 60)
    at_one = _fly(UAVEnv("random", 6, seed=3, curriculum={"enabled": True, "start": 1.0}, **SENSOR), 60)
    for a, b in zip(plain, at_one, strict=True):
        assert (a == b).all()


def test_the_level_and_its_tally_resume_exactly() -> None:
    config = {"curriculum": {"enabled": True, "episodes": 8, "success": 0.0}, **SENSOR}
    env = UAVEnv("random", 6, seed=1, **config)
    generator, td = torch.Generator().manual_seed(0), env.reset()
    for _ in range(60):
        _, td = env.step_and_maybe_reset(_random_policy(env, td, generator))
    saved_env, saved_td, saved_generator = env.state_dict(), td.clone(), generator.get_state()
    ahead, levels = [], []
    for _ in range(150):
        step, td = env.step_and_maybe_reset(_random_policy(env, td, generator))
        ahead.append(step["next"].exclude("world").clone())
        levels.append(env.curriculum_level)
    assert levels[0] < levels[-1]  # the level rose in the part that is replayed

    resumed = UAVEnv("random", 6, seed=99, **config)
    resumed.load_state_dict(saved_env)
    generator.set_state(saved_generator)
    td = saved_td
    for expected, level in zip(ahead, levels, strict=True):
        step, td = resumed.step_and_maybe_reset(_random_policy(resumed, td, generator))
        assert (step["next"].exclude("world") == expected).all()
        assert resumed.curriculum_level == level


def test_only_the_training_env_has_the_curriculum() -> None:
    cfg = make_config(*TINY, "env=random", "env.curriculum.enabled=true", "env.curriculum.start=0.5")
    training = build.make_training_env(cfg, torch.device("cpu")).base_env
    evaluation = build.make_env(cfg, num_envs=4, seed=0, device=torch.device("cpu"))
    assert training.curriculum_level == 0.5
    assert evaluation.curriculum_level == 1.0 and not evaluation.config.curriculum.enabled


@pytest.mark.parametrize(("params", "message"), [
    ({"start": 0.0}, "curriculum.start=0.0: must be in (0, 1]"),
    ({"step": 1.5}, "curriculum.step=1.5: must be in (0, 1]"),
    ({"success": 2}, "curriculum.success=2: must be in [0, 1]"),
    ({"episodes": 0}, "curriculum.episodes=0: must be an integer >= 1"),
    ({"level": 1}, "curriculum: unknown parameter(s) ['level']"),
])
def test_bad_curriculum_settings_are_refused_naming_them(params, message) -> None:
    with pytest.raises(ValueError, match=re.escape(message)):
        UAVEnv("random", 2, seed=0, curriculum=params, **SENSOR)


def test_a_fixed_map_refuses_a_curriculum() -> None:
    with pytest.raises(ValueError, match=r"needs map='random'.*not map='mixed'"):
        UAVEnv("mixed", 2, curriculum={"enabled": True})


def test_training_logs_the_level_and_the_summary_keeps_it(tmp_path: Path) -> None:
    summary = train(make_config(*TINY, "env=random", "env.observation=sensor", "env.reward.shaping=none",
                                "env.curriculum.enabled=true", "env.curriculum.episodes=2", "total_frames=1024",
                                "env.curriculum.success=0", "env.random.batch=8", "logger=csv"), tmp_path)
    assert summary["curriculum_level"] > 0.25
    logged = (next(tmp_path.glob("logs/*/scalars/train/curriculum_level.csv"))).read_text().split()
    assert logged[0].endswith(",0.25") or float(logged[0].split(",")[1]) >= 0.25
    assert float(logged[-1].split(",")[1]) == summary["curriculum_level"]
