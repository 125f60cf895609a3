"""Parameter validation and value coercion shared by every parameter dataclass.

Pure functions (no I/O). Each check raises ``ValueError("name: must ..., got x")`` so the
caller can prefix the key path (``swarm.separation.distance_m: ...``). ``coerce`` checks a
raw value (from TOML, a CLI override or a radio control command) against a field's type hint
and is the one coercer used by ``swarmnet.config`` and ``swarmnet.radio.params``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable
from typing import Any


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def positive(name: str, value: float) -> None:
    """Raise unless ``value`` is a finite number > 0."""
    if not (_is_number(value) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")


def positive_or_inf(name: str, value: float) -> None:
    """Raise unless ``value`` is a number > 0 (``inf`` allowed: an unbounded quantity)."""
    if not (_is_number(value) and value > 0):
        raise ValueError(f"{name}: must be > 0, got {value!r}")


def non_negative(name: str, value: float) -> None:
    """Raise unless ``value`` is a finite number >= 0."""
    if not (_is_number(value) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")


def finite(name: str, value: float) -> None:
    """Raise unless ``value`` is a finite number."""
    if not (_is_number(value) and math.isfinite(value)):
        raise ValueError(f"{name}: must be finite, got {value!r}")


def unit_interval(name: str, value: float) -> None:
    """Raise unless ``value`` is a probability in [0, 1] (NaN fails)."""
    if not (_is_number(value) and 0.0 <= value <= 1.0):
        raise ValueError(f"{name}: must be in [0, 1], got {value!r}")


def one_of(name: str, value: str, allowed: tuple[str, ...]) -> None:
    """Raise unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"{name}: must be one of {', '.join(allowed)}, got {value!r}")


BuildSection = Callable[[type, object, str], Any]
"""Builds a nested dataclass from a raw table: ``(cls, table, path) -> instance``."""


def coerce(value: object, hint: Any, path: str, build: BuildSection | None = None) -> Any:
    """``value`` checked against the type ``hint`` (ints accepted for floats, lists for tuples).

    A dataclass hint takes an instance as is, or a table built with ``build``. Raises
    ``ValueError("path: must be ..., got x")``; an element of a tuple is named ``path[i]``.
    """
    if dataclasses.is_dataclass(hint) and isinstance(hint, type):
        if isinstance(value, hint):
            return value
        if build is None:
            raise ValueError(f"{path}: must be a table, got {value!r}")
        return build(hint, value, path)
    if hint is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{path}: must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{path}: must be an integer, got {value!r}")
        return value
    if hint is float:
        if not _is_number(value):
            raise ValueError(f"{path}: must be a number, got {value!r}")
        return float(typing.cast(float, value))
    if hint is str:
        if not isinstance(value, str):
            raise ValueError(f"{path}: must be a string, got {value!r}")
        return value
    origin = typing.get_origin(hint)
    if origin is tuple:
        return _coerce_tuple(value, typing.get_args(hint), path, build)
    if origin in (types.UnionType, typing.Union):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None and len(options) < len(typing.get_args(hint)):
            return None
        errors = []
        for option in options:
            try:
                return coerce(value, option, path, build)
            except ValueError as exc:
                errors.append(exc)
        raise errors[0]
    return value


def _coerce_tuple(
    value: object, args: tuple[Any, ...], path: str, build: BuildSection | None
) -> tuple[Any, ...]:
    if not isinstance(value, list | tuple):
        raise ValueError(f"{path}: must be an array, got {value!r}")
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(coerce(v, args[0], f"{path}[{i}]", build) for i, v in enumerate(value))
    if len(value) != len(args):
        raise ValueError(f"{path}: must have {len(args)} entries, got {value!r}")
    return tuple(
        coerce(v, a, f"{path}[{i}]", build)
        for i, (v, a) in enumerate(zip(value, args, strict=True))
    )
