"""Parameter dataclasses (``[swarm]``, ``[odometry]``, ``[radio]``, ``[flight]``) from TOML tables.

Keys and types are checked here (through ``swarmnet.core.validate.coerce``); ranges by each
dataclass's own ``__post_init__``, whose ``ValueError`` gets the key path put in front.
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from swarmnet.core.validate import coerce
from swarmnet.errors import ConfigError

T = TypeVar("T")


def build_params(cls: type[T], table: object, path: str) -> T:
    """Build parameter dataclass ``cls`` from a TOML table, checking keys and types.

    The dataclass's own ``__post_init__`` checks ranges and raises ``ValueError("field: ...")``;
    we prefix the key path so the message reads ``swarm.separation.distance_m: ...``.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path}: must be a table, got {table!r}")
    assert dataclasses.is_dataclass(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{path}.{unknown[0]}: unknown key (known: {', '.join(sorted(fields)) or 'none'})"
        )
    values: dict[str, Any] = {}
    for key, value in table.items():
        values[key] = _convert(value, hints[key], f"{path}.{key}")
    try:
        return cls(**values)
    except ValueError as exc:
        raise ConfigError(f"{path}.{exc}" if ":" in str(exc) else f"{path}: {exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _convert(value: object, hint: Any, path: str) -> Any:
    try:
        return coerce(value, hint, path, build=_build_section)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def _build_section(cls: type, value: object, path: str) -> Any:
    # ``coerce`` speaks ValueError (it is core); turned back into ConfigError by ``_convert``.
    try:
        return build_params(cls, value, path)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
