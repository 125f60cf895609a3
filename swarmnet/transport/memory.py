"""In-process ``Bus``: synchronous delivery, deterministic order (subscription order)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import TypeVar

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
            self.bus._routes.clear()


@dataclass(eq=False)
class _MemoryPolled(_MemorySubscription):
    """A polled subscription: ``put`` appends to a ring that ``drain`` empties."""

    ring: deque[tuple[str, bytes]] = field(default_factory=deque)

    def drain(self) -> list[tuple[str, bytes]]:
        """Every sample put since the last call, oldest first; ``[]`` once closed."""
        if self.closed:
            return []
        out = list(self.ring)
        self.ring.clear()
        return out


_Sub = TypeVar("_Sub", bound=_MemorySubscription)


@dataclass
class MemoryBus:
    """A bus inside one process: ``put`` calls every matching handler before it returns."""

    _subscriptions: list[_MemorySubscription] = field(default_factory=list)
    _closed: bool = False
    _routes: dict[str, tuple[_MemorySubscription, ...]] = field(default_factory=dict)
    """Matching subscriptions per concrete key; cleared whenever subscriptions change.
    ``swarm sim`` puts on the same few keys every loop, so matching is done once per key."""

    def put(self, key: str, payload: bytes) -> None:
        """Deliver ``payload`` to every matching subscriber, at once, in this thread."""
        if self._closed:
            return
        route = self._routes.get(key)
        if route is None:
            check_concrete(key)
            route = tuple(s for s in self._subscriptions if key_matches(s.key_expr, key))
            self._routes[key] = route
        # A tuple snapshot: a handler may subscribe or close while we iterate.
        for sub in route:
            if not sub.closed:
                sub.handler(key, payload)

    def subscribe(self, key_expr: str, handler: Handler) -> _MemorySubscription:
        """Call ``handler(key, payload)`` for every put matching ``key_expr``."""
        return self._add(_MemorySubscription(self, key_expr, handler), "subscribe")

    def subscribe_polled(self, key_expr: str, capacity: int = 256) -> _MemoryPolled:
        """Keep every put matching ``key_expr`` (the last ``capacity``) until ``drain``."""
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        ring: deque[tuple[str, bytes]] = deque(maxlen=capacity)
        polled = _MemoryPolled(self, key_expr, lambda k, p: ring.append((k, p)), ring=ring)
        return self._add(polled, "subscribe_polled")

    def _add(self, sub: _Sub, what: str) -> _Sub:
        if self._closed:
            raise TransportError(f"{what}({sub.key_expr!r}) on a closed MemoryBus")
        self._subscriptions.append(sub)
        self._routes.clear()  # the routes are matched again with it
        return sub

    def close(self) -> None:
        """Drop every subscription."""
        for sub in list(self._subscriptions):
            sub.close()
        self._closed = True
