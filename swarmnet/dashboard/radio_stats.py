"""The radio's counters as the dashboard shows them, from a radio stats payload.

The payload: a msgpack map (JSON object accepted too) of counter name -> number,
at the top level or under a ``"counters"`` or ``"c"`` map (the runtime's ``RadioStats``
message, kind ``rstats``, uses ``c`` and puts reject counts by reason under ``r``);
header keys (``v``, ``k``, ``src``, ``seq``, ``t``), flags and non-numeric values are ignored.
The names are the radio's (``swarmnet.radio.channel.COUNTER_KEYS`` plus ``rejected``), shown in the
order they come. A payload that is not a map is counted as rejected (reason ``malformed``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any, Final

import msgpack

__all__ = ["parse_radio_stats"]

_HEADER_KEYS: Final = frozenset({"v", "k", "src", "seq", "t"})


def parse_radio_stats(payload: bytes) -> dict[str, float] | None:
    """The counters in a radio stats payload (this module's docstring), ``None`` if it has none.

    The radio's ``RadioStats`` message (kind ``rstats``) keeps its counters under ``c`` and
    its reject counts by reason under ``r``; those are summed into ``rejected`` unless the
    counters already carry one.
    """
    obj: Any
    try:
        obj = msgpack.unpackb(payload, raw=False, strict_map_key=True, max_bin_len=0)
    except Exception:  # not msgpack: maybe JSON; anything else is garbage
        try:
            obj = json.loads(payload)
        except (ValueError, UnicodeDecodeError):
            return None
    if not isinstance(obj, dict):
        return None
    table: Mapping[Any, Any] = obj
    for name in ("counters", "c"):
        if isinstance(obj.get(name), dict):
            table = obj[name]
            break
    counters = _numbers(table)
    rejects = obj.get("r")
    if isinstance(rejects, dict) and "rejected" not in counters:
        counters["rejected"] = sum(_numbers(rejects).values())
    return counters


def _numbers(table: Mapping[Any, Any]) -> dict[str, float]:
    """The finite numeric entries of ``table`` with short string names, header keys left out."""
    out: dict[str, float] = {}
    for name, value in table.items():
        if not isinstance(name, str) or name in _HEADER_KEYS or len(name) > 64:
            continue
        # bool is an int subclass; a flag (``fin``) is not a counter.
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue
        if isinstance(value, float) and not math.isfinite(value):
            continue
        out[name] = value
    return out
