"""The envelope every wire message shares, for the codec and its per-kind bodies.

Every payload is a msgpack map ``{"v": SCHEMA_VERSION, "k": kind, "src": id, "seq": n,
"t": stamp, ...body}`` (``swarmnet.transport.codec``); this module builds that header and reads a
required body field.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

from swarmnet.transport.validate import TYPE, Rejected

SCHEMA_VERSION: Final = 2
"""2: an ``RxBatch``'s rows and delivery times are binary (``swarmnet.transport.rx_rows``); 1 sent
them as msgpack arrays."""

Decoder = Callable[[dict[str, Any], int, int, float], Any]
"""A body decoder: (the map, checked src, seq, stamp) -> the message."""


def header(kind: str, src: int, seq: int, stamp: float) -> dict[str, Any]:
    """The common header of a ``kind`` message (the body is added to this map)."""
    return {"v": SCHEMA_VERSION, "k": kind, "src": src, "seq": seq, "t": stamp}


def field(d: dict[str, Any], key: str) -> object:
    """A required field of a decoded map; ``Rejected`` (reason ``type``) when it is missing."""
    try:
        return d[key]
    except KeyError:
        raise Rejected(TYPE, f"missing field {key!r}") from None
