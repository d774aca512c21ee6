"""Keys a config may hold: every key of a composed config must be a field of its schema (nested groups alike).

Merged onto a structured schema, a key Hydra let in with ``+key=value`` would be kept as a stray attribute and
never read; :func:`check_known_keys` refuses it with the fields it is close to.
"""

from __future__ import annotations

import dataclasses
import difflib
import types
import typing
from typing import Any

from omegaconf import DictConfig

from uav_rl.config.checks import ConfigError

__all__ = ["check_known_keys", "unknown_key_message"]


def check_known_keys(cfg: DictConfig, schema: type, prefix: str = "") -> None:
    """Refuse the first key of ``cfg`` that is not a field of ``schema`` (nested dataclasses checked alike).

    Raises:
        ConfigError: ``algo.lr: not a field of algo (did you mean algo.lr_actor or algo.lr_critic?)``.
    """
    names = {f.name for f in dataclasses.fields(schema)}
    types_ = typing.get_type_hints(schema)
    for key, value in cfg.items_ex(resolve=False):
        key = str(key)
        if key not in names:
            raise ConfigError(unknown_key_message(prefix + key, sorted(names)))
        nested = _dataclass_of(types_.get(key))
        if nested is not None and isinstance(value, DictConfig) and len(value):  # (a null group has no keys)
            check_known_keys(value, nested, prefix=f"{prefix}{key}.")


def unknown_key_message(full_key: str, fields: list[str]) -> str:
    """``KEY: not a field of GROUP`` and the fields it is close to (difflib's, and those it is a part of), or the
    list of fields when none is close."""
    group, _, name = full_key.rpartition(".")
    close = [f for f in fields if name and (f.startswith(name) or (len(f) > 1 and name.startswith(f)))]
    close += [f for f in difflib.get_close_matches(name, fields, n=3) if f not in close]
    close += [f for f in fields if name and name in f and f not in close]
    where = group or "the config"
    prefix = f"{group}." if group else ""
    if close:
        hint = "did you mean " + " or ".join(prefix + f for f in close[:3]) + "?"
    else:
        hint = f"its fields: {', '.join(fields)}"
    return f"{full_key}: not a field of {where} ({hint})"


def _dataclass_of(hint: Any) -> type | None:
    """The dataclass a field's type names (``FDConfig | None`` -> FDConfig), else None."""
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return hint
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        found = [arg for arg in typing.get_args(hint) if isinstance(arg, type) and dataclasses.is_dataclass(arg)]
        return found[0] if len(found) == 1 else None
    return None
