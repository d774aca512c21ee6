"""Maps: the built-in layouts, YAML/dict loading with validation, and the reachability check.

One module per step from a map argument to the tensors the env steps on: ``spec`` (the :class:`MapSpec`
record and :class:`MapError`), ``builtin`` (the paper's layouts), ``limits`` (what a file, a map and the grids
over it may cost), ``loading`` (names, files and dicts, read within those limits),
``validation`` (whether a layout can be flown), ``reachability`` (whether its goal can be reached) and
``tensors`` (layouts as padded obstacle tensors, the padding told by its shape). The random-map generator is
:mod:`uav_rl.env.generator`.
"""

from uav_rl.env.maps.builtin import BUILTIN_MAPS, MAP_NAMES
from uav_rl.env.maps.loading import MAP_KEYS, MOVING_KEYS, load_map, map_from_dict
from uav_rl.env.maps.reachability import goal_reachable, reachable_on_grid, unreachable_reason
from uav_rl.env.maps.spec import MOVING_MODES, PAPER_BOUNDS, MapError, MapSpec, MovingObstacle
from uav_rl.env.maps.tensors import PAD_COORDINATE, PAD_THRESHOLD, RandomLayouts, obstacle_tensors
from uav_rl.env.maps.validation import obstacle_distance_at, validate_map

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
