"""The one transport contract every part of swarmnet talks to.

A ``Bus`` moves opaque byte payloads between key expressions, like Zenoh does. ``MemoryBus``
(one process, used by ``swarm sim``) and ``ZenohBus`` (real network) both implement it and pass
the same contract test suite, so code above the bus cannot tell them apart.

Key expressions follow Zenoh: ``/``-separated chunks, ``*`` matches exactly one chunk, ``**``
matches zero or more chunks, and a *verbatim* chunk (one starting with ``@``, as in
``@swarm/...``) is matched only by the same chunk, never by a wildcard. The sub-chunk wildcard
``$*`` matches any run of characters inside one chunk (``uav$*`` matches ``uav0``, ``uav12``
and ``uav``, not ``radio``); the keys module uses it so that UAV patterns miss the
infrastructure chunks.

Contract details both buses honour (tests/integration/test_bus_contract.py):
- samples from one publisher arrive in the order they were put, payload bytes unchanged;
- ``put`` on a key with a wildcard raises ``ValueError``; ``put`` after ``close`` is a no-op
  (shutdown races between a loop and a callback must not crash);
- ``subscribe`` after ``close`` raises ``TransportError``;
- ``Subscription.close`` and ``Bus.close`` are idempotent; after ``Subscription.close``
  returns the handler is not called again;
- a polled subscription (``subscribe_polled``) keeps samples, in order, until ``drain``
  takes them; a full one drops its oldest; after close ``drain`` returns nothing.
Delivery differs and code must not rely on either: MemoryBus calls handlers synchronously
inside ``put`` (and lets their exceptions propagate, so bugs surface in tests); ZenohBus calls
them later on Zenoh's threads (and logs and counts their exceptions).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Protocol

Handler = Callable[[str, bytes], None]
"""Called with (key, payload) for each sample that matches a subscription."""


class Subscription(Protocol):
    """A handle on a subscription; ``close()`` ends it."""

    def close(self) -> None:
        """Stop delivering to the handler; idempotent."""


class PolledSubscription(Subscription, Protocol):
    """A subscription without a handler: samples wait until the subscriber takes them."""

    def drain(self) -> list[tuple[str, bytes]]:
        """Every ``(key, payload)`` received since the last call, oldest first; never blocks;
        ``[]`` once closed."""


class Bus(Protocol):
    """The transport contract both runners use: put, subscribe, close (docs/formats.md)."""

    def put(self, key: str, payload: bytes) -> None:
        """Publish ``payload`` on ``key`` (a concrete key, no wildcards)."""

    def subscribe(self, key_expr: str, handler: Handler) -> Subscription:
        """Deliver every later sample whose key matches ``key_expr`` to ``handler``.

        Handlers must not block: on ZenohBus they run on the library's threads.
        """

    def subscribe_polled(self, key_expr: str, capacity: int = 256) -> PolledSubscription:
        """Keep every later matching sample (the newest ``capacity``; the oldest is dropped
        when full) until the caller's ``drain``: no handler and, on ZenohBus, no Python
        thread per sample (the realtime UAV's radio batches, issue 13)."""

    def close(self) -> None:
        """Release every subscription and the session; idempotent."""


def check_concrete(key: str) -> str:
    """``key`` if it has no wildcard (a key one can ``put`` on); else ``ValueError``."""
    if "*" in key:
        raise ValueError(f"put needs a concrete key, got the key expression {key!r}")
    return key


def key_matches(key_expr: str, key: str) -> bool:
    """Whether concrete ``key`` matches ``key_expr`` with Zenoh's ``*`` and ``**`` rules."""
    return _match(key_expr.split("/"), key.split("/"))


def _match(pattern: list[str], chunks: list[str]) -> bool:
    if not pattern:
        return not chunks
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        # ``**`` spans zero or more chunks but, like ``*``, never a verbatim ``@`` chunk.
        for i in range(len(chunks) + 1):
            if _match(rest, chunks[i:]):
                return True
            if i < len(chunks) and chunks[i].startswith("@"):
                return False
        return False
    if not chunks:
        return False
    if head == chunks[0] or (head == "*" and not chunks[0].startswith("@")):
        return _match(rest, chunks[1:])
    if "$*" in head and not chunks[0].startswith("@") and _chunk_matches(head, chunks[0]):
        return _match(rest, chunks[1:])
    return False


def _chunk_matches(pattern: str, chunk: str) -> bool:
    """One chunk against a pattern with ``$*`` (any run of characters, possibly none)."""
    regex = ".*".join(re.escape(part) for part in pattern.split("$*"))
    return re.fullmatch(regex, chunk) is not None
