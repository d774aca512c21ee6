"""Shared fixtures of the env test suite: one CPU thread, tiny hand-made maps and a stepping helper."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest
import torch
from tensordict import TensorDictBase

# Two cores on the CI machine and many tiny tensors: threads only add contention.
torch.set_num_threads(1)

EMPTY_BOUNDS = [[-300.0, 800.0], [-300.0, 800.0]]


def empty_map(**overrides) -> dict:
    """A map dict (docs/ARCHITECTURE.md, "The map format") with no obstacles and a goal far from anything
    a few steps can reach."""
    spec = {
        "start": [0.0, 0.0],
        "goal": [500.0, 500.0],
        "goal_radius": 12.0,
        "bounds": EMPTY_BOUNDS,
        "circles": [],
        "rectangles": [],
    }
    spec.update(overrides)
    return spec


@pytest.fixture
def make_map() -> Callable[..., dict]:
    """``make_map(goal=[...], circles=[...], ...)``: an obstacle-free map dict with the given overrides."""
    return empty_map


@pytest.fixture
def fly() -> Callable[..., tuple[TensorDictBase, list[TensorDictBase]]]:
    """``fly(env, actions)``: reset, then step with each action (a float for every env, or a [N, 1] tensor).

    Returns the reset tensordict and the list of ``"next"`` tensordicts, one per step.
    """

    def run(env, actions: Sequence[float | torch.Tensor]) -> tuple[TensorDictBase, list[TensorDictBase]]:
        state = env.reset()
        first = state.clone()
        steps = []
        for action in actions:
            if not isinstance(action, torch.Tensor):
                action = torch.full((env.num_envs, 1), float(action))
            state.set("action", action.to(env.device))
            out = env.step(state)["next"]
            steps.append(out.clone())
            state = out
        return first, steps

    return run
