"""uav-rl: UAV path planning with PPO and FD-PPO on TorchRL.

``uav_rl.Planner`` (:mod:`uav_rl.api`) is the planner as a library; it is imported when first named, so that
``import uav_rl`` (and ``import uav_rl.env`` or ``uav_rl.export.observation``, which import this first) stays light.
"""

from typing import Any

import gymnasium

__version__ = "0.1.0"

ENV_ID = "UAVPathPlanning-v0"
_API_NAMES = ("FlightPath", "Planner", "PoseError")

# Registered by name only, so ``import uav_rl`` stays light: gymnasium imports uav_rl.gym (and matplotlib,
# which its render draws with) when ``gymnasium.make("UAVPathPlanning-v0")`` is called.
if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="uav_rl.gym:UAVGymEnv", max_episode_steps=None)


def __getattr__(name: str) -> Any:
    # Lazy for start-up cost only: uav_rl.api imports torch, torchrl and the env (seconds), which a bare
    # ``import uav_rl`` (gymnasium's registration, the numpy observation) must not pay.
    if name in _API_NAMES:
        from uav_rl import api

        return getattr(api, name)
    raise AttributeError(f"module 'uav_rl' has no attribute {name!r}")
