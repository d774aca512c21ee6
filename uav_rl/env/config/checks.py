"""The value checks every env config group shares: each raises ``ValueError`` naming the field."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

Config = TypeVar("Config", bound="DataclassInstance")


def build(cls: type[Config], params: dict[str, Any], where: str) -> Config:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(params) - names)
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {unknown}; allowed: {sorted(names)}")
    return cls(**params)


def integer(value: Any) -> bool:
    # bool is an int subclass: max_steps=True would silently mean 1. And an int64, what the tensors hold.
    return isinstance(value, int) and not isinstance(value, bool) and -(2**63) <= value < 2**63


def finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and abs(float(value)) < float("inf")


def positive(name: str, value: Any) -> None:
    if not finite(value) or value <= 0:
        raise ValueError(f"{name}={value!r}: must be a finite number > 0")
