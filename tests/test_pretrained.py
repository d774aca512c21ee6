"""The shipped generalists: small, safe to load, the default flies a paper map it never trained on."""

from __future__ import annotations

import torch

from tests.helpers import make_config
from uav_rl import build
from uav_rl.checkpoint import PRETRAINED, PRETRAINED_DIR, load_checkpoint, load_policy, resolve_checkpoint
from uav_rl.config import DistilConfig, FlyConfig
from uav_rl.evaluation import run_episodes
from uav_rl.flight import flown_policy
from uav_rl.planners.shield import Shield


def test_the_distilled_generalist_is_small_and_is_the_default() -> None:
    assert PRETRAINED == PRETRAINED_DIR / "generalist_distilled.pt"
    assert PRETRAINED.is_file() and PRETRAINED.stat().st_size < 2_000_000
    assert resolve_checkpoint(None) == PRETRAINED
    state = load_checkpoint(None)  # weights_only: it holds tensors and plain containers only
    assert state["config"]["env"]["map"] == "random" and state["config"]["shield"] is True


def test_it_flies_a_paper_map_it_never_trained_on() -> None:
    record = load_policy(PRETRAINED).with_changes({"env.map": "mixed"})
    env = build.make_env(record.config, num_envs=8, seed=1, device=torch.device("cpu"))
    policy = flown_policy(record, env, FlyConfig(map="mixed"))
    assert isinstance(policy, Shield)  # flown inside the shield, as it was trained
    results = run_episodes(env, policy)
    assert results.success.all()  # 8 seeded headings (the benchmark measures the rate: 100 % on mixed)


def test_the_short_path_generalist_is_shipped_by_name() -> None:
    path = resolve_checkpoint("generalist_charge")
    assert path == PRETRAINED_DIR / "generalist_charge.pt" and path.stat().st_size < 2_000_000
    assert resolve_checkpoint("generalist") == PRETRAINED_DIR / "generalist.pt"
    state = load_checkpoint("generalist_charge")
    assert state["config"]["env"]["map"] == "random" and state["config"]["env"]["reward"]["step_cost"] == -2.0


def test_the_shield_trained_generalist_is_shipped_and_flies_inside_the_shield() -> None:
    path = resolve_checkpoint("generalist_shielded")
    assert path == PRETRAINED_DIR / "generalist_shielded.pt" and path.stat().st_size < 2_000_000
    state = load_checkpoint("generalist_shielded")
    geodesic = state["config"]["env"]["geodesic"]
    assert state["config"]["shield"] is True
    assert (geodesic["resolution"], geodesic["inflation"], geodesic["inflation_speed"]) == (5.0, 2.5, 0.25)
    record = load_policy("generalist_shielded")
    env = build.make_env(record.config, num_envs=2, seed=0, device=torch.device("cpu"))
    policy = flown_policy(record, env, FlyConfig(map="mixed"))
    assert isinstance(policy, Shield)  # flown as it was trained


def test_the_distilled_generalist_is_the_shielded_ones_recipe_distilled_with_the_defaults() -> None:
    # Made by ``python -m uav_rl.distil checkpoint=generalist_shielded seed=3`` (uav_rl/pretrained/README.md).
    distilled, start = load_checkpoint("generalist_distilled"), load_checkpoint("generalist_shielded")
    assert load_policy("generalist_distilled").config == load_policy("generalist_shielded").config  # the same env
    record = distilled["distil"]
    assert record["source"] == "generalist_shielded" and record["seed"] == 3
    defaults = vars(DistilConfig())
    changed = {k: v for k, v in record.items() if k in defaults and v != defaults[k]}
    assert changed == {"checkpoint": "generalist_shielded", "seed": 3, "progress": False}
    assert distilled["critic"].keys() == start["critic"].keys()
    assert any(not torch.equal(distilled["actor"][k], start["actor"][k]) for k in start["actor"])


def test_the_sensed_generalist_is_shipped_by_name_and_flies_a_map_it_has_to_discover() -> None:
    # Made by ``python -m uav_rl.train experiment=generalist_sensed`` (seed 0; uav_rl/pretrained/README.md).
    path = resolve_checkpoint("generalist_sensed")
    assert path == PRETRAINED_DIR / "generalist_sensed.pt" and path.stat().st_size < 2_000_000
    record = load_policy("generalist_sensed")
    sensing = record.config.env.sensing
    assert record.config.env.map_knowledge == "sensed" and (sensing.prior, sensing.prior_max) == (0.0, 1.0)
    assert record.config.shield is True
    flown = record.with_changes({"env.map": "mixed", "env.sensing.prior_max": 0.0})  # nothing known beforehand
    env = build.make_env(flown.config, num_envs=4, seed=1, device=torch.device("cpu"))
    assert env.known_map is not None
    results = run_episodes(env, flown_policy(flown, env, FlyConfig(map="mixed")))
    assert results.success.all()  # 4 seeded headings (the study measures the rates: docs/studies/sensed-maps.md)
    assert results.discovered is not None and bool((results.discovered > 0).all())


def test_the_wind_generalist_is_its_recipe_and_flies_a_paper_map_in_wind() -> None:
    # Made by ``python -m uav_rl.train experiment=generalist_wind`` (seed 0, its checkpoints/last.pt;
    # uav_rl/pretrained/README.md): the stored config is the recipe's, key for key (the logger aside).
    path = resolve_checkpoint("generalist_wind")
    assert path == PRETRAINED_DIR / "generalist_wind.pt" and path.stat().st_size < 2_000_000
    record = load_policy("generalist_wind")
    recipe = make_config("experiment=generalist_wind", "logger=csv")
    assert record.config == recipe and record.frames == 301056
    assert record.config.env.observe_drift and record.config.shield_drift
    flown = record.with_changes({"env.map": "mixed", "env.disturbance.wind": 5.0})  # every episode at 5 m/s
    env = build.make_env(flown.config, num_envs=4, seed=1, device=torch.device("cpu"))
    policy = flown_policy(flown, env, FlyConfig(map="mixed", shield_margin=2.0))
    assert isinstance(policy, Shield) and policy.lookahead.drift  # in the shield predicting the measured wind
    results = run_episodes(env, policy)
    assert results.success.all()  # 4 seeded headings (docs/studies/robustness.md measures the rates)


def test_the_patrol_generalist_is_its_recipe_and_flies_among_patrols_without_the_shield() -> None:
    # Made by ``python -m uav_rl.train experiment=generalist_patrols`` (seed 0, its checkpoints/best.pt).
    path = resolve_checkpoint("generalist_patrols")
    assert path == PRETRAINED_DIR / "generalist_patrols.pt" and path.stat().st_size < 2_000_000
    record = load_policy("generalist_patrols")
    assert record.config == make_config("experiment=generalist_patrols", "logger=csv", "progress=false")
    assert record.config.env.observed_moving == 4 and record.config.shield is False
    flown = record.with_changes({"env.map": "mixed_moving"})
    env = build.make_env(flown.config, num_envs=8, seed=1, device=torch.device("cpu"))
    policy = flown_policy(flown, env, FlyConfig(map="mixed_moving"))
    assert not isinstance(policy, Shield)  # alone, as it was trained
    results = run_episodes(env, policy)
    # 8 seeded headings among 4 patrols: it flies 96 % of mixed_moving's 100 benchmark episodes (the study measures
    # the rates), so all but one of 8 here is what a working policy gives and a broken one does not.
    assert int(results.success.sum()) >= 7
