"""Frozen dataclasses built from plain tables (TOML, JSON), every value checked against its
field's type and allowed range (``metadata={"range": (lo, hi)}`` or ``{"choices": ...}``); a
bad value raises ``ConfigError`` naming the field."""

from __future__ import annotations

import math
import typing
from dataclasses import fields, is_dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

D = typing.TypeVar("D", bound="DataclassInstance")  # a configuration dataclass


class ConfigError(ValueError):
    """An invalid configuration value; the message names the field first (``forest.trees:
    ...``, or the option: ``--goto: ...``) and then what is allowed."""

    @property
    def field(self) -> str:
        """The field or option the message names (its text before the first ``: ``)."""
        return str(self).partition(": ")[0]


def number(value: float, kind: type = float) -> str:
    """``value`` as a message shows it: an integer field's in digits (``4294967295``, never
    ``4.29497e+09`` or ``1.0``), a number's in the shortest exact form without a trailing
    ``.0`` (``90``, ``0.001``, ``1000000``, ``1e-09``)."""
    if kind is int and float(value).is_integer():
        return str(int(value))
    text = repr(float(value))
    return text.removesuffix(".0")


def _coerce(value: Any, hint: Any, name: str, meta: typing.Mapping[str, Any]) -> Any:
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected true or false, got {value!r}")
        return value
    if hint in (int, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if hint is int and ok and not float(value).is_integer():
            ok = False
        if not ok or not math.isfinite(value):
            raise ConfigError(f"{name}: expected {'an integer' if hint is int else 'a number'}, "
                              f"got {value!r}")
        value = hint(value)
        lo, hi = meta.get("range", (-math.inf, math.inf))
        if not lo <= value <= hi:
            raise ConfigError(f"{name}: {number(value, hint)} is outside the allowed range "
                              f"{number(lo, hint)}..{number(hi, hint)}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(f"{name}: {value!r} is not one of {', '.join(choices)}")
        return value
    raise TypeError(f"config cannot handle {hint!r} of {name}")


def build(cls: type[D], table: typing.Mapping[str, Any], prefix: str = "") -> D:
    """Build dataclass ``cls`` from a (nested) mapping, validating every value."""
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in fields(cls)}
    for key in table:
        if key not in known:
            raise ConfigError(f"{prefix}{key}: unknown field (known: {', '.join(known)})")
    values = {}
    for name, f in known.items():
        if name not in table:
            continue
        hint, value = hints[name], table[name]
        if isinstance(hint, type) and is_dataclass(hint):
            if not isinstance(value, dict):
                raise ConfigError(f"{prefix}{name}: expected a table")
            values[name] = build(hint, value, f"{prefix}{name}.")
        else:
            values[name] = _coerce(value, hint, f"{prefix}{name}", f.metadata)
    try:
        return cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{prefix}{exc}") from None
