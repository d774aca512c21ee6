"""Where each episode's world comes from: one fixed map, or a pool of generated ones.

A :class:`LayoutSource` hands out the ``world`` rows of the envs being reset (as a TensorDict the env
writes into its output), keeps the geodesic field of every env's world when the config needs one (a cache
of the world, too large for the tensordict), and saves and restores everything it owns for an exact resume.

``source`` holds the interface and a map's world tensors, ``fixed`` and ``random_pool`` the two sources,
``curriculum`` the random maps' level and ``marcher`` the background process that marches their fields.
"""

from __future__ import annotations

import torch

from uav_rl.env.config import EnvConfig
from uav_rl.env.layouts.curriculum import Curriculum
from uav_rl.env.layouts.fixed import FixedLayout
from uav_rl.env.layouts.marcher import FIELD_CHUNK, FieldJob, FieldMarcher
from uav_rl.env.layouts.random_pool import RandomPool
from uav_rl.env.layouts.source import WINDOW_PAD, LayoutSource, world_of, world_tensordict
from uav_rl.env.maps import MapSpec

__all__ = [
    "FIELD_CHUNK",
    "WINDOW_PAD",
    "Curriculum",
    "FieldJob",
    "FieldMarcher",
    "FixedLayout",
    "LayoutSource",
    "RandomPool",
    "layout_source",
    "world_of",
    "world_tensordict",
]


def layout_source(map: MapSpec | str, config: EnvConfig, num_envs: int, device: torch.device) -> LayoutSource:
    """The source for a loaded map (:func:`uav_rl.env.maps.load_map`'s result)."""
    if map == "random":
        return RandomPool(MapSpec(name="random"), config, num_envs, device)
    assert isinstance(map, MapSpec)
    return FixedLayout(map, config, num_envs, device)
