"""Maps: the built-in layouts, YAML/dict loading with validation, and the reachability check.

One module per step from a map argument to the tensors the env steps on: ``spec`` (the :class:`MapSpec`
record and :class:`MapError`), ``builtin`` (the paper's layouts), ``limits`` (what a file, a map and the grids
over it may cost), ``loading`` (names, files and dicts, read within those limits),
``validation`` (whether a layout can be flown), ``reachability`` (whether its goal can be reached),
``tensors`` (layouts as padded obstacle tensors, the padding told by its shape) and ``flood_fill`` (whether each
generated layout of a batch can be flown). The random-map generator is :mod:`uav_rl.env.generator`.

Reading and validating a map needs no torch (``python -m uav_rl.fly`` flies without it): the two torch modules,
``tensors`` and ``flood_fill``, are imported when one of their names is first asked of this package.
"""

from typing import TYPE_CHECKING, Any

from uav_rl.env.maps.builtin import BUILTIN_MAPS, MAP_NAMES
from uav_rl.env.maps.loading import MAP_KEYS, MOVING_KEYS, load_map, map_from_dict
from uav_rl.env.maps.reachability import goal_reachable, unreachable_reason
from uav_rl.env.maps.spec import MOVING_MODES, PAPER_BOUNDS, MapError, MapSpec, MovingObstacle
from uav_rl.env.maps.validation import obstacle_distance_at, validate_map

if TYPE_CHECKING:
    from uav_rl.env.maps.flood_fill import reachable_on_grid
    from uav_rl.env.maps.tensors import PAD_COORDINATE, PAD_THRESHOLD, RandomLayouts, obstacle_tensors

_TORCH_NAMES = {"PAD_COORDINATE": "tensors", "PAD_THRESHOLD": "tensors", "RandomLayouts": "tensors",
                "obstacle_tensors": "tensors", "reachable_on_grid": "flood_fill"}

__all__ = [
    "BUILTIN_MAPS",
    "MAP_KEYS",
    "MAP_NAMES",
    "MOVING_KEYS",
    "MOVING_MODES",
    "PAD_COORDINATE",
    "PAD_THRESHOLD",
    "PAPER_BOUNDS",
    "MapError",
    "MapSpec",
    "MovingObstacle",
    "RandomLayouts",
    "goal_reachable",
    "load_map",
    "map_from_dict",
    "obstacle_distance_at",
    "obstacle_tensors",
    "reachable_on_grid",
    "unreachable_reason",
    "validate_map",
]


def __getattr__(name: str) -> Any:
    # Lazy for start-up cost only (see the module docstring).
    if name in _TORCH_NAMES:
        import importlib

        return getattr(importlib.import_module(f"uav_rl.env.maps.{_TORCH_NAMES[name]}"), name)
    raise AttributeError(f"module 'uav_rl.env.maps' has no attribute {name!r}")
