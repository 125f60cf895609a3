"""The one transport contract every part of swarmnet talks to.

A ``Bus`` moves opaque byte payloads between key expressions, like Zenoh does. ``MemoryBus``
(one process, used by ``swarm sim``) and ``ZenohBus`` (real network) both implement it and pass
the same contract test suite, so code above the bus cannot tell them apart.

Key expressions follow Zenoh: ``/``-separated chunks, ``*`` matches exactly one chunk, ``**``
matches zero or more chunks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

Handler = Callable[[str, bytes], None]
"""Called with (key, payload) for each sample that matches a subscription."""


class Subscription(Protocol):
    def close(self) -> None:
        """Stop delivering to the handler; idempotent."""


class Bus(Protocol):
    def put(self, key: str, payload: bytes) -> None:
        """Publish ``payload`` on ``key`` (a concrete key, no wildcards)."""

    def subscribe(self, key_expr: str, handler: Handler) -> Subscription:
        """Deliver every later sample whose key matches ``key_expr`` to ``handler``.

        Handlers must not block: on ZenohBus they run on the library's threads.
        """

    def close(self) -> None:
        """Release every subscription and the session; idempotent."""


def key_matches(key_expr: str, key: str) -> bool:
    """Whether concrete ``key`` matches ``key_expr`` with Zenoh's ``*`` and ``**`` rules."""
    return _match(key_expr.split("/"), key.split("/"))


def _match(pattern: list[str], chunks: list[str]) -> bool:
    if not pattern:
        return not chunks
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_match(rest, chunks[i:]) for i in range(len(chunks) + 1))
    if not chunks:
        return False
    if head == "*" or head == chunks[0]:
        return _match(rest, chunks[1:])
    return False
