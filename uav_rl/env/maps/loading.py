"""Reading a map argument: a built-in name, a YAML file or a dict, parsed field by field and validated."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Literal, overload

import yaml

from uav_rl.env.maps.builtin import BUILTIN_MAPS, MAP_NAMES
from uav_rl.env.maps.spec import MOVING_MODES, MapError, MapSpec, MovingObstacle
from uav_rl.env.maps.validation import validate_map

MAP_KEYS = ("start", "goal", "goal_radius", "bounds", "circles", "rectangles", "moving")
MOVING_KEYS = ("radius", "speed", "waypoints", "offset", "mode")


def load_map(source: str | Path | dict[str, Any] | MapSpec) -> MapSpec | str:
    """Resolve a map argument: a built-in name, a YAML path, a dict or a :class:`MapSpec`.

    Returns the validated :class:`MapSpec`, or the string ``"random"`` for the generator.

    Raises:
        MapError: unknown name, missing or broken file, or an invalid layout.
    """
    if isinstance(source, MapSpec):
        validate_map(source)
        return source
    if isinstance(source, dict):
        return map_from_dict(source)
    text = str(source)
    if text == "random":
        return "random"
    if text in BUILTIN_MAPS:
        return BUILTIN_MAPS[text]
    path = Path(text).expanduser()
    if path.suffix.lower() not in (".yaml", ".yml", ".json") and not path.exists():
        raise MapError(f"map={text!r}: not a built-in map {list(MAP_NAMES)} nor a YAML file")
    if not path.is_file():
        raise MapError(f"map={text!r}: file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise MapError(f"map={text!r}: broken YAML ({first_line})") from None
    if not isinstance(data, dict):
        raise MapError(f"map={text!r}: must hold a mapping with keys {list(MAP_KEYS)}, got {type(data).__name__}")
    return map_from_dict(data, name=path.stem)


def map_from_dict(data: dict[str, Any], *, name: str = "custom") -> MapSpec:
    """Parse and validate a map dict (docs/ARCHITECTURE.md, "The map format")."""
    unknown = sorted(set(data) - set(MAP_KEYS))
    if unknown:
        raise MapError(f"map: unknown key(s) {unknown}; allowed: {list(MAP_KEYS)}")
    default = MapSpec()
    spec = MapSpec(
        start=_vector(data.get("start", default.start), "start", 2),
        goal=_vector(data.get("goal", default.goal), "goal", 2),
        goal_radius=_number(data.get("goal_radius", default.goal_radius), "goal_radius"),
        bounds=_bounds(data.get("bounds", default.bounds)),
        circles=tuple(_vector(c, f"circles[{i}]", 3) for i, c in enumerate(data.get("circles") or ())),
        rectangles=tuple(_vector(r, f"rectangles[{i}]", 4) for i, r in enumerate(data.get("rectangles") or ())),
        name=name,
        moving=tuple(_moving(m, f"moving[{i}]") for i, m in enumerate(_list(data.get("moving"), "moving"))),
    )
    validate_map(spec)
    return spec


def _list(value: Any, field: str) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, (list, tuple)):
        raise MapError(f"map.{field}={value!r}: must be a list")
    return list(value)


def _moving(entry: Any, field: str) -> MovingObstacle:
    """One ``moving`` entry, with types checked here and ranges in :func:`validate_map`."""
    if not isinstance(entry, dict):
        raise MapError(f"map.{field}={entry!r}: must be a mapping with keys {list(MOVING_KEYS)}")
    unknown = sorted(set(entry) - set(MOVING_KEYS))
    if unknown:
        raise MapError(f"map.{field}: unknown key(s) {unknown}; allowed: {list(MOVING_KEYS)}")
    for key in ("radius", "speed", "waypoints"):
        if key not in entry:
            raise MapError(f"map.{field}.{key}: missing (required: radius, speed, waypoints)")
    waypoints = entry["waypoints"]
    if not isinstance(waypoints, (list, tuple)):
        raise MapError(f"map.{field}.waypoints={waypoints!r}: must be a list of [x, y] points")
    mode = entry.get("mode", "pingpong")
    if mode not in MOVING_MODES:
        raise MapError(f"map.{field}.mode={mode!r}: must be one of {list(MOVING_MODES)}")
    return MovingObstacle(
        radius=_number(entry["radius"], f"{field}.radius"),
        speed=_number(entry["speed"], f"{field}.speed"),
        waypoints=tuple(_vector(w, f"{field}.waypoints[{j}]", 2) for j, w in enumerate(waypoints)),
        offset=_number(entry.get("offset", 0.0), f"{field}.offset"),
        mode=mode,
    )


@overload
def _vector(value: Any, field: str, length: Literal[2]) -> tuple[float, float]: ...
@overload
def _vector(value: Any, field: str, length: Literal[3]) -> tuple[float, float, float]: ...
@overload
def _vector(value: Any, field: str, length: Literal[4]) -> tuple[float, float, float, float]: ...
def _vector(value: Any, field: str, length: int) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise MapError(f"map.{field}={value!r}: must be a list of {length} numbers")
    return tuple(_number(v, field) for v in value)


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise MapError(f"map.{field}={value!r}: must be a finite number")
    return float(value)


def _bounds(value: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise MapError(f"map.bounds={value!r}: must be [[x_lo, x_hi], [y_lo, y_hi]]")
    x_range, y_range = (_vector(v, "bounds", 2) for v in value)
    return (x_range, y_range)
