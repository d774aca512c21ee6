"""uav-rl: UAV path planning with PPO and FD-PPO on TorchRL."""

import gymnasium

__version__ = "0.1.0"

ENV_ID = "UAVPathPlanning-v0"

# Registered by name only, so ``import uav_rl`` stays light: gymnasium imports uav_rl.gym (and matplotlib,
# which its render draws with) when ``gymnasium.make("UAVPathPlanning-v0")`` is called.
if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="uav_rl.gym:UAVGymEnv", max_episode_steps=None)
