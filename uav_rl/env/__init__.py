"""The UAV world of the paper: maps, geometry, kinematics, reward and the batched TorchRL env.

The configs and maps need no torch; :class:`UAVEnv` (torch, TorchRL) is imported when first named, so that reading
and validating a map (``python -m uav_rl.fly``, which flies without torch) does not pay for it.
"""

from typing import TYPE_CHECKING, Any

from uav_rl.env.config import EnvConfig, RandomMapConfig, RewardConfig
from uav_rl.env.maps import BUILTIN_MAPS, MAP_NAMES, MapError, MapSpec, MovingObstacle, load_map

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    # Lazy for start-up cost only (see the module docstring).
    if name == "UAVEnv":
        from uav_rl.env.uav_env import UAVEnv

        return UAVEnv
    raise AttributeError(f"module 'uav_rl.env' has no attribute {name!r}")
