"""Reading one table of a scenario file: a mapping whose keys are all known.

A module of its own because both ``swarmnet.config`` and ``swarmnet.faults`` read tables and
``config`` imports ``faults``: the helper in either would make the two packages a cycle.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from swarmnet.errors import ConfigError


def read_table(value: object, path: str, allowed: set[str]) -> Mapping[str, Any]:
    """``value`` as a table whose keys are all in ``allowed`` (the first unknown one is named)."""
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path}: must be a table, got {value!r}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown key (known: {', '.join(sorted(allowed))})")
    return value
