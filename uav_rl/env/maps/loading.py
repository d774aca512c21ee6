"""Reading a map argument: a built-in name, a YAML file or a dict, parsed field by field and validated.

A file is read within the limits of :mod:`uav_rl.env.maps.limits` (its size, then while PyYAML builds it: the
nesting depth, the nodes it expands to with aliases counted at their expanded size, and duplicate keys), so a
hostile file is refused with one line before it costs memory. Every value is then checked for its type before
it is used: whatever a file holds, the outcome is a :class:`MapSpec` or one :class:`MapError` line.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any, Literal, overload

import yaml

from uav_rl.env.maps.builtin import BUILTIN_MAPS, MAP_NAMES
from uav_rl.env.maps.limits import MAX_FILE_BYTES, MAX_WAYPOINTS, MAX_YAML_DEPTH, MAX_YAML_NODES
from uav_rl.env.maps.spec import MOVING_MODES, MapError, MapSpec, MovingObstacle
from uav_rl.env.maps.validation import check_counts, validate_map

MAP_KEYS = ("start", "goal", "goal_radius", "bounds", "circles", "rectangles", "moving")
MOVING_KEYS = ("radius", "speed", "waypoints", "offset", "mode")
SHOWN_CHARACTERS = 80
"""A value quoted in a refusal is cut to this many characters (a refusal stays one readable line)."""


def load_map(source: str | Path | dict[str, Any] | MapSpec) -> MapSpec | str:
    """Resolve a map argument: a built-in name, a YAML path, a dict or a :class:`MapSpec`.

    Returns the validated :class:`MapSpec`, or the string ``"random"`` for the generator.

    Raises:
        MapError: unknown name, missing, unreadable or broken file, a file beyond the limits, or an invalid layout.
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
    data = _read_yaml(path, text)
    if not isinstance(data, dict):
        raise MapError(f"map={text!r}: must hold a mapping with keys {list(MAP_KEYS)}, got {type(data).__name__}")
    return map_from_dict(data, name=path.stem)


def _read_yaml(path: Path, text: str) -> Any:
    """The file's YAML document, read within the limits (one :class:`MapError` line otherwise)."""
    try:
        with path.open("rb") as handle:  # read at most one byte past the limit: a special file has no size
            raw = handle.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise MapError(f"map={text!r}: cannot be read ({error.strerror or type(error).__name__})") from None
    if len(raw) > MAX_FILE_BYTES:
        size = path.stat().st_size
        shown = f"{size} bytes" if size > MAX_FILE_BYTES else f"more than {MAX_FILE_BYTES} bytes"
        raise MapError(f"map={text!r}: {shown}: at most {MAX_FILE_BYTES} bytes (env.maps.limits.MAX_FILE_BYTES)")
    try:
        return yaml.load(raw, Loader=_LimitedLoader)  # a SafeLoader, with limits
    except _Refused as refused:
        raise MapError(f"map={text!r}: {refused}") from None
    except yaml.YAMLError as error:
        raise MapError(f"map={text!r}: broken YAML ({_first_line(error)})") from None
    except (ValueError, RecursionError) as error:  # e.g. an integer of more digits than Python converts
        raise MapError(f"map={text!r}: unreadable value ({_first_line(error).split('; ')[0]})") from None


def _first_line(error: BaseException) -> str:
    lines = str(error).splitlines()
    return lines[0] if lines else type(error).__name__


class _Refused(Exception):
    """A limit of :class:`_LimitedLoader`, reached while reading."""


class _LimitedLoader(yaml.SafeLoader):
    """PyYAML's safe loader, counting while it composes: collection depth, nodes (an alias counted at the size
    of the node it repeats, so shared structure cannot multiply unseen), and duplicate keys in a mapping."""

    def __init__(self, stream: Any) -> None:
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0
        self._expanded: dict[str, int] = {}  # anchor -> nodes of its node, aliases expanded

    def _count(self, nodes: int) -> None:
        self._nodes += nodes
        if self._nodes > MAX_YAML_NODES:
            raise _Refused(f"expands to more than {MAX_YAML_NODES} YAML nodes (aliases counted at their expanded "
                           f"size): at most {MAX_YAML_NODES} (env.maps.limits.MAX_YAML_NODES)")

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            self._count(self._expanded.get(event.anchor, 1))  # (an alias to an anchor still open counts 1)
            return super().compose_node(parent, index)
        if self._depth >= MAX_YAML_DEPTH:
            raise _Refused(f"nests collections deeper than {MAX_YAML_DEPTH} levels (line {event.start_mark.line + 1}):"
                           f" at most {MAX_YAML_DEPTH} (env.maps.limits.MAX_YAML_DEPTH)")
        before = self._nodes
        self._count(1)
        self._depth += 1
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        if getattr(event, "anchor", None) is not None:
            self._expanded[event.anchor] = self._nodes - before
        return node

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":  # keys a merge brings may be overridden: not duplicates
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # unhashable: SafeConstructor refuses it below
                continue
            if duplicate:
                raise _Refused(f"duplicate key {_show(key)} (line {key_node.start_mark.line + 1}): each key may "
                               "appear once in a mapping")
        mapping: dict[Any, Any] = super().construct_mapping(node, deep=deep)
        return mapping


def map_from_dict(data: dict[str, Any], *, name: str = "custom") -> MapSpec:
    """Parse and validate a map dict (docs/ARCHITECTURE.md, "The map format")."""
    if not isinstance(data, dict):
        raise MapError(f"map={_show(data)}: must be a mapping with keys {list(MAP_KEYS)}")
    unknown = sorted((key for key in data if key not in MAP_KEYS), key=str)
    if unknown:
        raise MapError(f"map: unknown key(s) {_show(unknown)}; allowed: {list(MAP_KEYS)}")
    circles = _list(data.get("circles"), "circles")
    rectangles = _list(data.get("rectangles"), "rectangles")
    moving = _list(data.get("moving"), "moving")
    check_counts(len(circles), len(rectangles), len(moving))  # before any entry is parsed
    default = MapSpec()
    spec = MapSpec(
        start=_vector(data.get("start", default.start), "start", 2),
        goal=_vector(data.get("goal", default.goal), "goal", 2),
        goal_radius=_number(data.get("goal_radius", default.goal_radius), "goal_radius"),
        bounds=_bounds(data.get("bounds", default.bounds)),
        circles=tuple(_vector(c, f"circles[{i}]", 3) for i, c in enumerate(circles)),
        rectangles=tuple(_vector(r, f"rectangles[{i}]", 4) for i, r in enumerate(rectangles)),
        name=name,
        moving=tuple(_moving(m, f"moving[{i}]") for i, m in enumerate(moving)),
    )
    validate_map(spec)
    return spec


def _show(value: Any) -> str:
    """``repr(value)``, cut to :data:`SHOWN_CHARACTERS` (and never an error: an int of 5000 digits has no repr)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):
        text = f"<{type(value).__name__}>"
    return text if len(text) <= SHOWN_CHARACTERS else text[: SHOWN_CHARACTERS - 3] + "..."


def _list(value: Any, field: str) -> list[Any]:
    if value is None:
        return []
    if not isinstance(value, (list, tuple)):
        raise MapError(f"map.{field}={_show(value)}: must be a list")
    return list(value)


def _moving(entry: Any, field: str) -> MovingObstacle:
    """One ``moving`` entry, with types checked here and ranges in :func:`validate_map`."""
    if not isinstance(entry, dict):
        raise MapError(f"map.{field}={_show(entry)}: must be a mapping with keys {list(MOVING_KEYS)}")
    unknown = sorted((key for key in entry if key not in MOVING_KEYS), key=str)
    if unknown:
        raise MapError(f"map.{field}: unknown key(s) {_show(unknown)}; allowed: {list(MOVING_KEYS)}")
    for key in ("radius", "speed", "waypoints"):
        if key not in entry:
            raise MapError(f"map.{field}.{key}: missing (required: radius, speed, waypoints)")
    waypoints = entry["waypoints"]
    if not isinstance(waypoints, (list, tuple)):
        raise MapError(f"map.{field}.waypoints={_show(waypoints)}: must be a list of [x, y] points")
    if len(waypoints) > MAX_WAYPOINTS:
        raise MapError(f"map.{field}.waypoints: {len(waypoints)} points: at most {MAX_WAYPOINTS} "
                       "(env.maps.limits.MAX_WAYPOINTS)")
    mode = entry.get("mode", "pingpong")
    if not isinstance(mode, str) or mode not in MOVING_MODES:
        raise MapError(f"map.{field}.mode={_show(mode)}: must be one of {list(MOVING_MODES)}")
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
        raise MapError(f"map.{field}={_show(value)}: must be a list of {length} numbers")
    return tuple(_number(v, field) for v in value)


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise MapError(f"map.{field}={_show(value)}: must be a finite number{_exponent_hint(value)}")
    try:
        number = float(value)
    except OverflowError:  # an int beyond float's range (about 1.8e308)
        raise MapError(f"map.{field}={_show(value)}: must be a finite number (too large for a float)") from None
    if not math.isfinite(number):
        raise MapError(f"map.{field}={_show(value)}: must be a finite number")
    return number


def _exponent_hint(value: Any) -> str:
    """YAML 1.1 (PyYAML) reads ``1e6`` and ``1.5e6`` as strings: it wants a dot and a signed exponent."""
    if not isinstance(value, str) or len(value) > SHOWN_CHARACTERS:
        return ""
    match = re.fullmatch(r"([-+]?(?:\d+\.?\d*|\.\d+))[eE](\d+)", value.strip())
    if match is None:
        return ""
    mantissa = match.group(1) if "." in match.group(1) else match.group(1) + ".0"
    return f" (YAML reads {value!r} as a string: write {mantissa}e+{match.group(2)})"


def _bounds(value: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise MapError(f"map.bounds={_show(value)}: must be [[x_lo, x_hi], [y_lo, y_hi]]")
    x_range, y_range = (_vector(v, "bounds", 2) for v in value)
    return (x_range, y_range)
