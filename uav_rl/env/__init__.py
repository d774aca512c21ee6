"""The UAV world of the paper: maps, geometry, kinematics, reward and the batched TorchRL env."""

from uav_rl.env.config import EnvConfig, RandomMapConfig, RewardConfig
from uav_rl.env.maps import BUILTIN_MAPS, MAP_NAMES, MapError, MapSpec, MovingObstacle, load_map
from uav_rl.env.uav_env import UAVEnv

__all__ = [
    "BUILTIN_MAPS",
    "MAP_NAMES",
    "EnvConfig",
    "MapError",
    "MapSpec",
    "MovingObstacle",
    "RandomMapConfig",
    "RewardConfig",
    "UAVEnv",
    "load_map",
]
