"""The one place msgpack appears: ``encode(msg) -> bytes`` and ``decode(cls, data) -> msg``.

A message travels as a msgpack map of its fields plus ``schema``. ``decode`` rebuilds the
dataclass and validates it: every field present and of its declared type, numbers finite,
fixed-size tuples of the right length, the schema version known, then a valid ``sender`` and
the message's own ``check()``. Anything else raises ``DecodeError`` with the reason, never
another exception.
"""

from __future__ import annotations

import math
import types
import typing
from dataclasses import fields
from functools import cache
from typing import Any, TypeVar

import msgpack

from common.keys import valid_name

T = TypeVar("T")

MAX_PAYLOAD = 4 * 1024 * 1024
MAX_ITEMS = 100_000
MAX_STR = 4096


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected type; ``str()`` gives the reason."""


def encode(msg: Any) -> bytes:
    """Serialise a message dataclass, with its schema version."""
    body = {f.name: getattr(msg, f.name) for f in fields(msg)}
    body["schema"] = type(msg).SCHEMA
    return msgpack.packb(body, use_bin_type=True)


@cache
def _field_types(cls: type) -> tuple[tuple[str, Any], ...]:
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name]) for f in fields(cls))


def _convert(value: Any, hint: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise DecodeError(f"{where}: expected a number, got {type(value).__name__}")
        value = float(value)
        if not math.isfinite(value):
            raise DecodeError(f"{where}: {value} is not finite")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise DecodeError(f"{where}: expected a bool, got {type(value).__name__}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise DecodeError(f"{where}: expected an integer, got {type(value).__name__}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise DecodeError(f"{where}: expected a string, got {type(value).__name__}")
        if len(value) > MAX_STR:
            raise DecodeError(f"{where}: string longer than {MAX_STR}")
        return value
    if origin is tuple:
        args = typing.get_args(hint)
        if not isinstance(value, list | tuple):
            raise DecodeError(f"{where}: expected a sequence, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            if len(value) > MAX_ITEMS:
                raise DecodeError(f"{where}: {len(value)} items, more than {MAX_ITEMS}")
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise DecodeError(f"{where}: expected {len(args)} items, got {len(value)}")
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin in (typing.Union, types.UnionType) and type(None) in typing.get_args(hint):
        if value is None:
            return None
        (inner,) = [a for a in typing.get_args(hint) if a is not type(None)]
        return _convert(value, inner, where)
    raise TypeError(f"codec cannot handle the type {hint!r} of {where}")


def decode(cls: type[T], data: bytes) -> T:
    """Rebuild and validate a ``cls`` message from ``data``; raise ``DecodeError`` on any fault."""
    if len(data) > MAX_PAYLOAD:
        raise DecodeError(f"payload of {len(data)} bytes exceeds {MAX_PAYLOAD}")
    try:
        body = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types
        raise DecodeError(f"not msgpack: {exc}") from None
    if not isinstance(body, dict):
        raise DecodeError(f"expected a map, got {type(body).__name__}")
    schema = body.pop("schema", None)
    if schema != cls.SCHEMA:  # type: ignore[attr-defined]
        raise DecodeError(f"{cls.__name__}: unknown schema version {schema!r}")
    names = _field_types(cls)
    extra = set(body) - {n for n, _ in names}
    if extra:
        raise DecodeError(f"{cls.__name__}: unknown fields {sorted(map(str, extra))}")
    values = {}
    for name, hint in names:
        if name not in body:
            raise DecodeError(f"{cls.__name__}: missing field {name!r}")
        values[name] = _convert(body[name], hint, f"{cls.__name__}.{name}")
    msg = cls(**values)
    try:
        if not valid_name(values.get("sender", "")):
            raise ValueError(f"sender {values.get('sender')!r} is not a valid id")
        msg.check()  # type: ignore[attr-defined]
    except ValueError as exc:
        raise DecodeError(f"{cls.__name__}: {exc}") from None
    return msg
