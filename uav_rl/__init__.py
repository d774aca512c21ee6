"""uav-rl: UAV path planning with PPO and FD-PPO on TorchRL."""

__version__ = "0.1.0"

from uav_rl.env import gym as _gym  # noqa: F401  registers "UAVPathPlanning-v0"
