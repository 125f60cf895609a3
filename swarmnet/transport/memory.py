"""In-process ``Bus``: synchronous delivery, deterministic order (subscription order)."""

from __future__ import annotations

from dataclasses import dataclass, field

from swarmnet.errors import TransportError
from swarmnet.transport.base import Handler, check_concrete, key_matches


@dataclass
class _MemorySubscription:
    bus: MemoryBus
    key_expr: str
    handler: Handler
    closed: bool = False

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.bus._subscriptions.remove(self)


@dataclass
class MemoryBus:
    """A bus inside one process: ``put`` calls every matching handler before it returns."""

    _subscriptions: list[_MemorySubscription] = field(default_factory=list)
    _closed: bool = False

    def put(self, key: str, payload: bytes) -> None:
        check_concrete(key)
        if self._closed:
            return
        # Copy: a handler may subscribe or close while we iterate.
        for sub in list(self._subscriptions):
            if not sub.closed and key_matches(sub.key_expr, key):
                sub.handler(key, payload)

    def subscribe(self, key_expr: str, handler: Handler) -> _MemorySubscription:
        if self._closed:
            raise TransportError(f"subscribe({key_expr!r}) on a closed MemoryBus")
        sub = _MemorySubscription(self, key_expr, handler)
        self._subscriptions.append(sub)
        return sub

    def close(self) -> None:
        for sub in list(self._subscriptions):
            sub.close()
        self._closed = True
