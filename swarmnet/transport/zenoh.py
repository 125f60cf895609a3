"""``ZenohBus``: the ``Bus`` contract on eclipse-zenoh 1.x, plus liveliness and router helpers.

Facts this module is built around (DESIGN §4, re-checked on zenoh 1.10.2):

- Multicast scouting is off and ``scouting/delay`` is 0: sessions find each other through
  explicit ``connect``/``listen`` endpoints and open in ~1-5 ms (the default waits ~500 ms)
  (``swarmnet.transport.zenoh_config``: the sessions' config, endpoints and ports).
- A client whose router is not listening yet fails ``zenoh.open`` at once ("Unable to connect
  to any of ..."); ``open_timeout_s`` retries until the router is up (the launcher's race).
- Handlers run on Zenoh's threads. **They must not block**: a slow handler fills a 256-slot
  queue and, under ``congestion="drop"``, samples are dropped silently. Decode, store, return;
  do the work in your own loop. A handler that raises is logged and counted
  (``handler_errors``), never propagated into Zenoh.
- ``close()`` must be called (use ``try/finally`` or ``with``): an open session keeps the
  interpreter from exiting (zenoh-python's non-daemon thread is joined before atexit hooks).
  As a safety net, buses still open when the main thread ends are closed by a watcher thread.
- Never ``fork`` after a session is open (the child hangs): start processes with
  ``subprocess``/spawn.
- A SIGKILLed process's liveliness token disappears in 1-3 ms (the TCP link closes); a
  SIGSTOPped one only after the lease (``lease_ms``, Zenoh's default 10 s).
- ``put`` on a declared publisher costs ~2 µs vs ~4 µs for ``Session.put``: publishers are
  declared once per key and cached.
- Shared memory is on by default, and a payload over 3 kB (``transport/shared_memory/
  transport_optimization/message_size_threshold``) between two processes of one host goes
  through it: the receiver then runs a "Watchdog Confirmator" thread that wakes ~20 times a
  second, and its ``net`` runtime wakes as often. ``NO_SHARED_MEMORY`` turns it off for a
  session (``swarm uav``; issue 13).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import zenoh

from swarmnet.errors import TransportError
from swarmnet.transport.base import Handler, check_concrete
from swarmnet.transport.zenoh_config import NO_SHARED_MEMORY as NO_SHARED_MEMORY
from swarmnet.transport.zenoh_config import Mode, make_config, zenoh_error_text
from swarmnet.transport.zenoh_config import free_tcp_port as free_tcp_port
from swarmnet.transport.zenoh_config import loopback_endpoint as loopback_endpoint

if TYPE_CHECKING:
    from swarmnet.transport.zenoh_polled import ZenohPolledSubscription

_log = logging.getLogger(__name__)

Congestion = Literal["drop", "block"]

# The one piece of module state, a safety net. A session left open hangs the interpreter at
# exit: zenoh-python runs a non-daemon thread, and ``threading._shutdown`` joins it *before*
# atexit hooks run, so an atexit hook never gets the chance. Instead a watcher thread waits for
# the main thread to finish (which happens at the start of shutdown) and closes every bus still
# open. The watcher is *not* a daemon: shutdown joins it, so the interpreter never finalizes
# while it is inside a native close (a daemon there aborted with "FATAL: exception not
# rethrown"). Code must still close its buses; this only turns a hang into a clean exit.
_open_buses: weakref.WeakSet[ZenohBus] = weakref.WeakSet()
_exit_watcher: list[threading.Thread] = []
_exit_watcher_lock = threading.Lock()

_CONGESTION = {"drop": zenoh.CongestionControl.DROP, "block": zenoh.CongestionControl.BLOCK}

LivelinessHandler = Callable[[str], None]
"""Called with the token's key expression when a token appears (PUT) or disappears (DELETE)."""


@dataclass(eq=False)
class ZenohSubscription:
    """A data or liveliness subscription; ``close`` is idempotent and stops delivery at once."""

    _bus: ZenohBus
    key_expr: str
    _subscriber: Any = None
    closed: bool = False

    def close(self) -> None:
        """Undeclare the subscriber; no handler starts after this returns (twice is harmless)."""
        if self.closed:
            return
        # Set first: the callback checks it, so no handler call starts after close() returns
        # even if Zenoh still has a sample in flight on another thread.
        self.closed = True
        self._bus._forget(self)
        sub, self._subscriber = self._subscriber, None
        if sub is not None and not self._bus.closed:
            try:
                sub.undeclare()
            except zenoh.ZError as e:  # already undeclared by a concurrent session close
                _log.debug("undeclare %s: %s", self.key_expr, e)


@dataclass(eq=False)
class LivelinessToken:
    """A declared liveliness token; ``close`` undeclares it (idempotent)."""

    key_expr: str
    _token: Any = None
    closed: bool = False

    def close(self) -> None:
        """Withdraw the token (watchers see it vanish). Closing twice is harmless."""
        if self.closed:
            return
        self.closed = True
        token, self._token = self._token, None
        if token is not None:
            try:
                token.undeclare()
            except zenoh.ZError as e:  # the session is already closed: token gone with it
                _log.debug("undeclare token %s: %s", self.key_expr, e)


@dataclass(eq=False)
class ZenohBus:
    """A ``Bus`` over one Zenoh session.

    ``mode="client"`` with ``connect=[router endpoint]`` is what every swarm process uses;
    ``mode="router"`` with ``listen=[...]`` is the router (see ``open_router``); ``mode="peer"``
    is supported but builds a full mesh with gossip, so the swarm avoids it (DESIGN §4).
    ``congestion`` applies to every ``put``: ``"drop"`` (default) never blocks the caller and may
    drop under overload, ``"block"`` waits for the queue (lockstep traffic, where a lost tick
    would stall the swarm until a timeout). ``express=True`` sends without batching (lower
    latency, more packets). ``extra`` sets further config paths (JSON5 values), e.g.
    ``{"transport/auth/usrpwd/user": '"uav1"'}``.

    Use as a context manager or call ``close()`` in ``finally``.
    """

    mode: Mode = "client"
    connect: Sequence[str] = ()
    listen: Sequence[str] = ()
    lease_ms: int | None = None
    congestion: Congestion = "drop"
    express: bool = False
    open_timeout_s: float = 0.0
    extra: dict[str, str] | None = None
    handler_errors: int = field(default=0, init=False)
    """Exceptions raised by handlers (logged, not propagated)."""
    _session: Any = field(default=None, init=False, repr=False)
    _publishers: dict[str, Any] = field(default_factory=dict, init=False, repr=False)
    _subscriptions: list[ZenohSubscription] = field(default_factory=list, init=False, repr=False)
    _tokens: list[LivelinessToken] = field(default_factory=list, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)
    _closed: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.congestion not in _CONGESTION:
            raise ValueError(f"congestion must be drop or block, got {self.congestion!r}")
        if self.open_timeout_s < 0:
            raise ValueError(f"open_timeout_s must be >= 0, got {self.open_timeout_s}")
        conf = make_config(
            mode=self.mode,
            connect=self.connect,
            listen=self.listen,
            lease_ms=self.lease_ms,
            extra=self.extra,
        )
        self._session = _open_with_retry(conf, self.open_timeout_s, self._describe())
        _open_buses.add(self)
        _start_exit_watcher()

    def _describe(self) -> str:
        where = ", ".join([*(f"connect {e}" for e in self.connect),
                           *(f"listen {e}" for e in self.listen)])  # fmt: skip
        return f"zenoh {self.mode} session ({where or 'no endpoints'})"

    # ------------------------------------------------------------------ Bus protocol

    @property
    def closed(self) -> bool:
        """True once ``close`` was called."""
        return self._closed

    def put(self, key: str, payload: bytes) -> None:
        """Publish ``payload`` on concrete ``key``; a no-op once the bus is closed."""
        publisher = self._publishers.get(key)
        if publisher is None:
            check_concrete(key)
            if self._closed:
                return
            publisher = self._declare_publisher(key)
            if publisher is None:
                return
        try:
            publisher.put(payload)
        except zenoh.ZError as e:
            if self._closed:  # lost a race with close(): same as put after close
                return
            raise TransportError(f"put on {key!r}: {zenoh_error_text(e)}") from e

    def _declare_publisher(self, key: str) -> Any:
        with self._lock:
            if self._closed:
                return None
            publisher = self._publishers.get(key)
            if publisher is None:
                try:
                    publisher = self._session.declare_publisher(
                        key,
                        congestion_control=_CONGESTION[self.congestion],
                        express=self.express,
                    )
                except zenoh.ZError as e:
                    raise TransportError(f"declare publisher {key!r}: {zenoh_error_text(e)}") from e
                self._publishers[key] = publisher
            return publisher

    def subscribe(self, key_expr: str, handler: Handler) -> ZenohSubscription:
        """Call ``handler(key, payload)`` on Zenoh's thread for each matching sample.

        The handler must return quickly (see the module docstring).
        """
        sub = ZenohSubscription(self, key_expr)

        def on_sample(sample: Any) -> None:
            if sub.closed:
                return
            try:
                handler(str(sample.key_expr), sample.payload.to_bytes())
            except Exception:
                # Zenoh would print the traceback and carry on; we log it with the key and
                # count it so the process health can report it.
                self.handler_errors += 1  # racy across threads; a health figure, not a ledger
                _log.exception("handler for %s raised", key_expr)

        sub._subscriber = self._declare(
            lambda s: s.declare_subscriber(key_expr, on_sample), f"subscribe {key_expr!r}"
        )
        self._remember(sub)
        return sub

    def subscribe_polled(self, key_expr: str, capacity: int = 256) -> ZenohPolledSubscription:
        """Keep each matching sample in Zenoh (a ring of ``capacity``, the oldest dropped when
        full; 256 is Zenoh's default channel size) until the caller's ``drain``: no handler, no
        Python thread (``swarmnet.transport.zenoh_polled``)."""
        from swarmnet.transport.zenoh_polled import ZenohPolledSubscription

        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        sub = ZenohPolledSubscription(self, key_expr)
        sub._subscriber = self._declare(
            lambda s: s.declare_subscriber(key_expr, zenoh.handlers.RingChannel(capacity)),
            f"subscribe (polled) {key_expr!r}",
        )
        self._remember(sub)
        return sub

    def close(self) -> None:
        """Undeclare everything and close the session; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            subs, self._subscriptions = self._subscriptions, []
            tokens, self._tokens = self._tokens, []
            self._publishers.clear()
        _open_buses.discard(self)
        for sub in subs:
            sub.closed = True  # the session close below undeclares them all at once
        for token in tokens:
            token.closed = True
        try:
            self._session.close()
        except zenoh.ZError as e:
            raise TransportError(f"close {self._describe()}: {zenoh_error_text(e)}") from e

    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ liveliness

    def declare_alive(self, key_expr: str) -> LivelinessToken:
        """Declare a liveliness token on ``key_expr`` (e.g. ``keys.alive(run, uav)``).

        It vanishes when closed, when the session closes, or when the process dies (after the
        lease if the process is frozen rather than dead).
        """
        token = LivelinessToken(key_expr)
        token._token = self._declare(
            lambda s: s.liveliness().declare_token(key_expr), f"declare token {key_expr!r}"
        )
        with self._lock:
            self._tokens.append(token)
        return token

    def subscribe_alive(
        self,
        key_expr: str,
        on_alive: LivelinessHandler,
        on_gone: LivelinessHandler,
        *,
        history: bool = True,
    ) -> ZenohSubscription:
        """Call ``on_alive(key)`` when a matching token appears and ``on_gone(key)`` when it
        disappears; with ``history`` tokens alive before the call are reported too.

        Handlers run on Zenoh's threads and must not block, like data handlers.
        """
        sub = ZenohSubscription(self, key_expr)

        def on_sample(sample: Any) -> None:
            if sub.closed:
                return
            try:
                if sample.kind == zenoh.SampleKind.PUT:
                    on_alive(str(sample.key_expr))
                else:
                    on_gone(str(sample.key_expr))
            except Exception:
                self.handler_errors += 1
                _log.exception("liveliness handler for %s raised", key_expr)

        sub._subscriber = self._declare(
            lambda s: s.liveliness().declare_subscriber(key_expr, on_sample, history=history),
            f"subscribe liveliness {key_expr!r}",
        )
        self._remember(sub)
        return sub

    # ------------------------------------------------------------------ internals

    def _declare(self, declare: Callable[[Any], Any], what: str) -> Any:
        if self._closed:
            raise TransportError(f"{what} on a closed ZenohBus")
        try:
            return declare(self._session)
        except zenoh.ZError as e:
            raise TransportError(f"{what}: {zenoh_error_text(e)}") from e

    def _remember(self, sub: ZenohSubscription) -> None:
        with self._lock:
            self._subscriptions.append(sub)

    def _forget(self, sub: ZenohSubscription) -> None:
        with self._lock, contextlib.suppress(ValueError):  # closed by Bus.close already
            self._subscriptions.remove(sub)


def _start_exit_watcher() -> None:
    with _exit_watcher_lock:
        if not _exit_watcher:
            watcher = threading.Thread(
                target=_close_when_main_exits, name="zenohbus-exit-watcher", daemon=False
            )
            watcher.start()
            _exit_watcher.append(watcher)


def _close_when_main_exits() -> None:
    threading.main_thread().join()
    for bus in list(_open_buses):
        try:
            bus.close()
        except TransportError as e:  # at exit there is nobody left to raise to
            _log.warning("closing %s at exit: %s", bus._describe(), e)


def _open_with_retry(conf: Any, timeout_s: float, what: str) -> Any:
    """``zenoh.open(conf)``, retried every 20 ms for ``timeout_s`` (a router may be starting)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return zenoh.open(conf)
        except zenoh.ZError as e:
            if time.monotonic() >= deadline:
                raise TransportError(f"cannot open {what}: {zenoh_error_text(e)}") from e
        time.sleep(0.02)


def open_router(port: int, *, host: str = "127.0.0.1", lease_ms: int | None = None) -> ZenohBus:
    """A router session listening on ``tcp/<host>:<port>`` (what ``swarm router`` runs).

    No ``zenohd`` binary ships on PyPI; a Python session in router mode does the same job.
    """
    return ZenohBus(mode="router", listen=[f"tcp/{host}:{port}"], lease_ms=lease_ms)


def open_client(
    port: int,
    *,
    host: str = "127.0.0.1",
    lease_ms: int | None = None,
    congestion: Congestion = "drop",
    open_timeout_s: float = 0.0,
) -> ZenohBus:
    """A client session connected to the router on ``tcp/<host>:<port>``."""
    return ZenohBus(
        mode="client",
        connect=[f"tcp/{host}:{port}"],
        lease_ms=lease_ms,
        congestion=congestion,
        open_timeout_s=open_timeout_s,
    )
