"""Readers of one scenario value each: type, finiteness and range checked, errors naming the key.

Every reader raises ``ConfigError("key.path: what is wrong, got VALUE")``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from swarmnet.core.types import Vec3
from swarmnet.errors import ConfigError

MAX_COORDINATE_M = 1e5
"""A coordinate farther from the origin than this (m) is taken as a typo."""


def read_str(table: Mapping[str, Any], key: str, default: str) -> str:
    """``table[key]`` (or ``default``) as a string; ``ConfigError`` naming ``key`` if not one."""
    value = table.get(key, default)
    if not isinstance(value, str):
        raise ConfigError(f"{key}: must be a string, got {value!r}")
    return value


def read_choice(table: Mapping[str, Any], key: str, default: str, allowed: tuple[str, ...]) -> str:
    """``table[key]`` (or ``default``), which must be one of ``allowed``."""
    value = table.get(key, default)
    if value not in allowed:
        raise ConfigError(f"{key}: must be one of {', '.join(allowed)}, got {value!r}")
    return str(value)


def read_int(table: Mapping[str, Any], key: str, default: int, *, lo: int, hi: int) -> int:
    """``table[key]`` (or ``default``) as an integer in [``lo``, ``hi``] (a bool is not one)."""
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{key}: must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(f"{key}: must be in [{lo}, {hi}], got {value}")
    return value


def read_number(
    table: Mapping[str, Any],
    key: str,
    default: float,
    *,
    lo: float,
    hi: float,
    strict_lo: bool = False,
    path: str | None = None,
) -> float:
    """``table[key]`` (or ``default``) as a finite float in [``lo``, ``hi``] (``lo`` excluded with
    ``strict_lo``); errors name ``path`` if given, else ``key``."""
    name = path or key
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{name}: must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be a finite number, got {value}")
    if value < lo or (strict_lo and value == lo) or value > hi:
        bound = f"> {lo}" if strict_lo else f">= {lo}"
        raise ConfigError(f"{name}: must be {bound} and <= {hi}, got {value}")
    return value


def read_vec3(value: object, path: str) -> Vec3:
    """An ``[x, y, z]`` array of finite numbers (m), each within ``MAX_COORDINATE_M``."""
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{path}: must be an array [x, y, z], got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{path}[{i}]: must be a finite number, got {v!r}")
        if abs(v) > MAX_COORDINATE_M:
            raise ConfigError(f"{path}[{i}]: must be within ±{MAX_COORDINATE_M:g} m, got {v}")
        out.append(float(v))
    return (out[0], out[1], out[2])
