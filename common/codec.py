"""The one place msgpack appears: ``encode(msg) -> bytes`` and ``decode(cls, data) -> msg``.

A message travels as a msgpack map of its fields plus ``schema``. ``decode`` rebuilds the
dataclass and validates it: every field present and of its declared type, numbers finite,
fixed-size tuples of the right length, the schema version known, then a valid ``sender`` and
the message's own ``check()``. Anything else raises ``DecodeError`` with the reason, never
another exception.
"""

from __future__ import annotations

import types
import typing
from collections.abc import Callable
from dataclasses import fields
from functools import cache
from typing import Any, TypeVar, cast

import msgpack

from common.keys import valid_name

T = TypeVar("T")

MAX_PAYLOAD = 4 * 1024 * 1024
MAX_ITEMS = 100_000
MAX_STR = 4096


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected type; ``str()`` gives the reason."""


@cache
def _names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def encode(msg: Any) -> bytes:
    """Serialise a message dataclass, with its schema version."""
    cls: Any = type(msg)
    body = {name: getattr(msg, name) for name in _names(cls)}
    body["schema"] = cls.SCHEMA
    return cast(bytes, msgpack.packb(body, use_bin_type=True))


Converter = Callable[[Any, str], Any]


def _fail(where: str, what: str, value: Any) -> DecodeError:
    return DecodeError(f"{where}: expected {what}, got {type(value).__name__}")


def _to_float(value: Any, where: str) -> float:
    kind = type(value)
    if kind is float:
        if value - value == 0.0:  # false for nan and +-inf
            return cast(float, value)
        raise DecodeError(f"{where}: {value} is not finite")
    if kind is int:
        return float(value)
    raise _fail(where, "a number", value)


def _to_int(value: Any, where: str) -> int:
    if type(value) is not int:
        raise _fail(where, "an integer", value)
    return value


def _to_bool(value: Any, where: str) -> bool:
    if type(value) is not bool:
        raise _fail(where, "a bool", value)
    return value


def _to_str(value: Any, where: str) -> str:
    if type(value) is not str:
        raise _fail(where, "a string", value)
    if len(value) > MAX_STR:
        raise DecodeError(f"{where}: string longer than {MAX_STR}")
    return value


def _to_bytes(value: Any, where: str) -> bytes:
    if type(value) is not bytes:
        raise _fail(where, "bytes", value)
    return value


def _sequence(value: Any, where: str) -> list[Any] | tuple[Any, ...]:
    if type(value) is not list and type(value) is not tuple:
        raise _fail(where, "a sequence", value)
    return value


def _converter(hint: Any) -> Converter:
    """A function that checks and converts one decoded value of type ``hint``."""
    simple = {float: _to_float, int: _to_int, bool: _to_bool, str: _to_str, bytes: _to_bytes}
    if hint in simple:
        return simple[hint]
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
        item = _converter(args[0])

        def variable(value: Any, where: str) -> tuple[Any, ...]:
            if len(_sequence(value, where)) > MAX_ITEMS:
                raise DecodeError(f"{where}: {len(value)} items, more than {MAX_ITEMS}")
            return tuple(item(v, f"{where}[{i}]") for i, v in enumerate(value))

        return variable
    if origin is tuple:
        items = [_converter(a) for a in args]

        def fixed(value: Any, where: str) -> tuple[Any, ...]:
            if len(_sequence(value, where)) != len(items):
                raise DecodeError(f"{where}: expected {len(items)} items, got {len(value)}")
            return tuple(c(v, where) for c, v in zip(items, value))

        if set(args) == {float}:  # the hot path (states, commands): finite floats as they came
            n = len(args)

            def floats(value: Any, where: str) -> tuple[Any, ...]:
                if type(value) is tuple and len(value) == n and set(map(type, value)) == {float}:
                    total = sum(value)
                    if total - total == 0.0:  # no nan or inf among them
                        return value
                return fixed(value, where)  # converts ints, or says what is wrong

            return floats
        return fixed
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        (inner,) = [_converter(a) for a in args if a is not type(None)]
        return lambda value, where: None if value is None else inner(value, where)
    raise TypeError(f"codec cannot handle the type {hint!r}")


@cache
def _schema(cls: type) -> tuple[tuple[str, str, Converter], ...]:
    """(field name, description for errors, converter) for every field of ``cls``."""
    hints = typing.get_type_hints(cls)
    return tuple((f.name, f"{cls.__name__}.{f.name}", _converter(hints[f.name]))
                 for f in fields(cls))


def decode(cls: type[T], data: bytes) -> T:
    """Rebuild and validate a ``cls`` message from ``data``; raise ``DecodeError`` on any fault."""
    if len(data) > MAX_PAYLOAD:
        raise DecodeError(f"payload of {len(data)} bytes exceeds {MAX_PAYLOAD}")
    try:
        body = msgpack.unpackb(data, raw=False, strict_map_key=True, use_list=False)
    except Exception as exc:  # msgpack raises several unrelated types
        raise DecodeError(f"not msgpack: {exc}") from None
    if not isinstance(body, dict):
        raise DecodeError(f"expected a map, got {type(body).__name__}")
    schema = body.pop("schema", None)
    if schema != cls.SCHEMA:  # type: ignore[attr-defined]
        raise DecodeError(f"{cls.__name__}: unknown schema version {schema!r}")
    schema = _schema(cast(type, cls))
    if len(body) != len(schema):
        extra = set(body) - {name for name, _, _ in schema}
        if extra:
            raise DecodeError(f"{cls.__name__}: unknown fields {sorted(map(str, extra))}")
    values = {}
    for name, where, convert in schema:
        if name not in body:
            raise DecodeError(f"{cls.__name__}: missing field {name!r}")
        values[name] = convert(body[name], where)
    msg = cls(**values)
    try:
        if not valid_name(values.get("sender", "")):
            raise ValueError(f"sender {values.get('sender')!r} is not a valid id")
        msg.check()  # type: ignore[attr-defined]
    except ValueError as exc:
        raise DecodeError(f"{cls.__name__}: {exc}") from None
    return msg
