"""One Bus contract, run against MemoryBus and ZenohBus (router + two client sessions).

MemoryBus delivers synchronously and ZenohBus on Zenoh's threads, so every check waits until
the expected samples arrived, with a deadline, for both. Nothing here sleeps: absence of
delivery is proven with a sentinel sent after the sample that must not arrive (one publisher's
samples arrive in order, which is itself part of the contract).
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.errors import TransportError
from swarmnet.transport import keys
from swarmnet.transport.base import Bus, PolledSubscription, key_matches
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, open_client, open_router

WAIT_S = 5.0


class Inbox:
    """A thread-safe handler that records ``(key, payload)`` and lets the test wait on it."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self.items: list[tuple[str, bytes]] = []

    def __call__(self, key: str, payload: bytes) -> None:
        with self._cond:
            self.items.append((key, payload))
            self._cond.notify_all()

    def wait_for(self, pred: Callable[[list[tuple[str, bytes]]], bool], timeout: float) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: pred(self.items), timeout)

    def wait_payload(self, payload: bytes, timeout: float = WAIT_S) -> bool:
        return self.wait_for(lambda items: any(p == payload for _, p in items), timeout)

    def real(self) -> list[tuple[str, bytes]]:
        """Everything but readiness probes."""
        with self._cond:
            return [(k, p) for k, p in self.items if not p.startswith(b"probe")]


def wait_until(pred: Callable[[], bool], timeout: float = WAIT_S) -> bool:
    """Poll ``pred`` every 5 ms until it holds or ``timeout`` passes."""
    deadline = time.monotonic() + timeout
    tick = threading.Event()  # never set: wait() is a bounded pause
    while not pred():
        if time.monotonic() >= deadline:
            return False
        tick.wait(0.005)
    return True


@dataclass
class Pair:
    """A publishing and a subscribing bus (the same object for MemoryBus)."""

    pub: Bus
    sub: Bus

    def ready(self, inbox: Inbox, probe_key: str) -> None:
        """Wait until samples put on ``probe_key`` reach ``inbox``.

        A Zenoh subscription takes a moment to propagate through the router; until then puts
        from the other session are not routed to it.
        """
        for attempt in range(int(WAIT_S / 0.05)):
            marker = b"probe%d" % attempt
            self.pub.put(probe_key, marker)
            if inbox.wait_payload(marker, timeout=0.05):
                return
        pytest.fail(f"subscription for {probe_key} never became ready")


@pytest.fixture(params=["memory", "zenoh"])
def pair(request: pytest.FixtureRequest) -> Iterator[Pair]:
    if request.param == "memory":
        bus = MemoryBus()
        try:
            yield Pair(bus, bus)
        finally:
            bus.close()
        return
    port = free_tcp_port()
    with contextlib.ExitStack() as stack:
        # Closing in reverse order (clients, then router) is what a clean shutdown does.
        # congestion="block": the contract is about routing, order and bytes. Under "drop" a
        # burst on a fresh session (e.g. a 100 kB payload) was lost ~1 run in 5 here.
        stack.enter_context(open_router(port))
        a = stack.enter_context(open_client(port, congestion="block"))
        b = stack.enter_context(open_client(port, congestion="block"))
        yield Pair(a, b)


def test_put_reaches_subscriber_with_bytes_intact(pair: Pair) -> None:
    inbox = Inbox()
    pair.sub.subscribe("t/data", inbox)
    pair.ready(inbox, "t/data")
    payloads = [bytes(range(256)), b"", b"\x00" * 100_000, "ünïcødé".encode()]
    for p in payloads:
        pair.pub.put("t/data", p)
    pair.pub.put("t/data", b"end")
    assert inbox.wait_payload(b"end"), [len(p) for _, p in inbox.items]
    assert inbox.real() == [("t/data", p) for p in [*payloads, b"end"]]


def test_wildcards(pair: Pair) -> None:
    patterns = ["swarm/r/*/rx", "swarm/r/**", "swarm/r/uav1/**", "swarm/r/*"]
    inboxes = {pattern: Inbox() for pattern in patterns}
    for pattern, inbox in inboxes.items():
        pair.sub.subscribe(pattern, inbox)
    for pattern, inbox in inboxes.items():
        pair.ready(inbox, "swarm/r/clock" if pattern == "swarm/r/*" else "swarm/r/uav1/rx")
    puts = [
        "swarm/r/uav1/rx",
        "swarm/r/uav2/rx",
        "swarm/r/uav1/tx/odom",
        "swarm/r",
        "swarm/r/clock",
        "swarm/r/radio/stats",
        "swarm/other/uav1/rx",
        "swarmx/r/uav1/rx",
    ]
    for key in puts:
        pair.pub.put(key, key.encode())
    # Sentinels, one per subscription, after all the puts above.
    pair.pub.put("swarm/r/uav1/rx", b"end")
    pair.pub.put("swarm/r/clock", b"end")
    for inbox in inboxes.values():
        assert inbox.wait_payload(b"end")
    got = {
        pattern: [k for k, p in inbox.real() if p != b"end"] for pattern, inbox in inboxes.items()
    }
    assert got == {
        "swarm/r/*/rx": ["swarm/r/uav1/rx", "swarm/r/uav2/rx"],
        "swarm/r/**": [k for k in puts if k.startswith("swarm/r/") or k == "swarm/r"],
        "swarm/r/uav1/**": ["swarm/r/uav1/rx", "swarm/r/uav1/tx/odom"],
        "swarm/r/*": ["swarm/r/clock"],
    }
    # The pure matcher agrees with what the bus delivered.
    for pattern, delivered in got.items():
        assert [k for k in puts if key_matches(pattern, k)] == delivered


def test_unsubscribe_stops_delivery(pair: Pair) -> None:
    gone, stays = Inbox(), Inbox()
    sub = pair.sub.subscribe("t/a", gone)
    pair.sub.subscribe("t/**", stays)
    pair.ready(gone, "t/a")
    pair.ready(stays, "t/a")
    pair.pub.put("t/a", b"before")
    assert gone.wait_payload(b"before") and stays.wait_payload(b"before")
    sub.close()
    sub.close()  # idempotent
    pair.pub.put("t/a", b"after")
    pair.pub.put("t/b", b"sentinel")
    assert stays.wait_payload(b"sentinel")
    assert stays.wait_payload(b"after", timeout=0)
    assert [p for _, p in gone.real()] == [b"before"]


def test_order_from_one_publisher_is_kept(pair: Pair) -> None:
    inbox = Inbox()
    pair.sub.subscribe("t/seq/*", inbox)
    pair.ready(inbox, "t/seq/probe")
    n = 200
    for i in range(n):
        # Two keys interleaved: order holds across the publisher's keys too.
        pair.pub.put(f"t/seq/{i % 2}", b"%d" % i)
    assert inbox.wait_payload(b"%d" % (n - 1))
    assert [int(p) for _, p in inbox.real()] == list(range(n))


def test_handler_may_put_on_the_same_bus(pair: Pair) -> None:
    """The radio relays from inside a handler: re-entrant put must work on both buses."""
    echoed = Inbox()
    pair.sub.subscribe("t/echo", echoed)

    def relay(key: str, payload: bytes) -> None:
        pair.sub.put("t/echo", payload)

    pair.sub.subscribe("t/in", relay)
    pair.ready(echoed, "t/in")
    pair.pub.put("t/in", b"relayed")
    assert echoed.wait_payload(b"relayed")


def test_close_is_idempotent_and_final(pair: Pair) -> None:
    inbox = Inbox()
    pair.sub.subscribe("t/x", inbox)
    pair.sub.close()
    pair.sub.close()
    pair.sub.put("t/x", b"ignored")  # put after close: a no-op, not an error
    with pytest.raises(TransportError):
        pair.sub.subscribe("t/y", inbox)
    assert inbox.real() == []


def test_put_needs_a_concrete_key(pair: Pair) -> None:
    for key in ["t/*", "t/**", "t/*/x"]:
        with pytest.raises(ValueError):
            pair.pub.put(key, b"x")


# ----------------------------------------------------------------------------- matcher vs zenoh

chunk = st.sampled_from(["a", "b", "@v", "uav0", "uav12", "uav", "radio"])
pattern_chunk = st.sampled_from(["a", "b", "@v", "*", "**", "uav$*", "$*0", "u$*v$*"])


@settings(max_examples=300, deadline=None)
@given(st.lists(pattern_chunk, min_size=1, max_size=5), st.lists(chunk, min_size=1, max_size=5))
def test_key_matches_agrees_with_zenoh(pattern: list[str], key: list[str]) -> None:
    import zenoh

    expr = zenoh.KeyExpr.autocanonize("/".join(pattern))
    concrete = "/".join(key)
    expected = zenoh.KeyExpr(str(expr)).intersects(zenoh.KeyExpr(concrete))
    assert key_matches(str(expr), concrete) == expected


# ----------------------------------------------------------------------------- ZenohBus only


def test_zenoh_errors_become_transport_errors() -> None:
    port = free_tcp_port()  # nobody listens there
    with pytest.raises(TransportError, match="cannot open"):
        open_client(port)
    with pytest.raises(ValueError):
        ZenohBus(mode="bogus")  # type: ignore[arg-type]
    with open_router(port) as router:
        with pytest.raises(TransportError, match="Invalid Key Expr"):
            router.subscribe("a//b", Inbox())
        with pytest.raises(TransportError):
            open_router(port)  # port taken


def test_zenoh_handler_exception_is_counted_not_fatal() -> None:
    port = free_tcp_port()
    with open_router(port), open_client(port) as a, open_client(port) as b:
        inbox = Inbox()

        def broken(key: str, payload: bytes) -> None:
            raise RuntimeError("handler bug")

        b.subscribe("t/x", broken)
        b.subscribe("t/x", inbox)
        Pair(a, b).ready(inbox, "t/x")
        a.put("t/x", b"still delivered")
        assert inbox.wait_payload(b"still delivered")
        # The broken handler runs on its own subscriber's callback, maybe after ``inbox``.
        assert wait_until(lambda: b.handler_errors >= 2)  # the probe and the sample


def test_liveliness_in_process() -> None:
    port = free_tcp_port()
    with open_router(port), open_client(port) as a, open_client(port) as b:
        events = Inbox()
        early = a.declare_alive(keys.alive("r", 1))  # declared before the subscriber
        b.subscribe_alive(keys.all_alive("r"), lambda k: events(k, b"+"), lambda k: events(k, b"-"))
        late = a.declare_alive(keys.alive("r", 2))
        assert events.wait_for(lambda items: len(items) >= 2, WAIT_S)
        early.close()
        early.close()
        assert events.wait_for(lambda items: (keys.alive("r", 1), b"-") in items, WAIT_S)
        a.close()  # closing the session takes its tokens with it
        assert events.wait_for(lambda items: (keys.alive("r", 2), b"-") in items, WAIT_S)
        late.close()  # after the session: still harmless
        assert sorted(events.items) == sorted(
            [
                (keys.alive("r", 1), b"+"),
                (keys.alive("r", 2), b"+"),
                (keys.alive("r", 1), b"-"),
                (keys.alive("r", 2), b"-"),
            ]
        )


CHILD = textwrap.dedent(
    """
    import sys, time
    from swarmnet.transport import keys
    from swarmnet.transport.zenoh import open_client
    bus = open_client(int(sys.argv[1]), open_timeout_s=5.0)
    try:
        bus.declare_alive(keys.alive("mp", 7))
        deadline = time.monotonic() + 30.0   # bounded even if the parent forgets us
        while time.monotonic() < deadline:
            bus.put(keys.tx_odom("mp", 7), b"hello")
            time.sleep(0.02)
    finally:
        bus.close()
    """
)


@pytest.mark.multiprocess
def test_sigkilled_process_is_seen_gone() -> None:
    """Another OS process publishes through our router; SIGKILL removes its token in ms."""
    port = free_tcp_port()
    with open_router(port) as router:
        data, alive = Inbox(), Inbox()
        router.subscribe(keys.all_tx_odom("mp"), data)
        router.subscribe_alive(
            keys.all_alive("mp"), lambda k: alive(k, b"+"), lambda k: alive(k, b"-")
        )
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(port)],
            start_new_session=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        try:
            assert data.wait_payload(b"hello", timeout=20.0), "no data from the child"
            assert alive.wait_payload(b"+", timeout=WAIT_S)
            assert data.items[0][0] == keys.tx_odom("mp", 7)
            os.killpg(child.pid, signal.SIGKILL)
            assert alive.wait_payload(b"-", timeout=3.0), "token of a killed process stayed"
            assert alive.items[-1] == (keys.alive("mp", 7), b"-")
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGKILL)
            child.wait(timeout=10)
            assert child.stderr is not None
            child.stderr.close()


FORGETFUL = textwrap.dedent(
    """
    from swarmnet.transport.zenoh import free_tcp_port, open_client, open_router
    port = free_tcp_port()
    router, client = open_router(port), open_client(port)
    client.subscribe("x/**", lambda key, payload: None)
    client.declare_alive("@swarm/r/uav1/alive")
    # no close(): without the exit watcher the interpreter hangs here forever
    """
)


@pytest.mark.multiprocess
def test_process_that_forgets_close_still_exits() -> None:
    child = subprocess.Popen(
        [sys.executable, "-c", FORGETFUL], start_new_session=True, stderr=subprocess.PIPE
    )
    try:
        _, err = child.communicate(timeout=15)
        assert child.returncode == 0, err.decode()
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.communicate(timeout=10)


def _drain_until(sub: PolledSubscription, last: bytes) -> list[tuple[str, bytes]]:
    """Everything ``sub`` received up to the sample ``last`` (with a deadline)."""
    got: list[tuple[str, bytes]] = []

    def arrived() -> bool:
        got.extend(sub.drain())
        return any(p == last for _, p in got)

    assert wait_until(arrived), got
    return got


def _ready_polled(pair: Pair, sub: PolledSubscription, key: str) -> None:
    """Wait until puts on ``key`` reach the polled ``sub`` (routing takes a moment), then
    drop the probes."""
    for attempt in range(int(WAIT_S / 0.05)):
        marker = b"probe%d" % attempt
        pair.pub.put(key, marker)
        if wait_until(lambda m=marker: any(p == m for _, p in sub.drain()), 0.05):
            return
    pytest.fail(f"polled subscription for {key} never became ready")


def test_polled_subscription_keeps_bytes_order_and_keys(pair: Pair) -> None:
    sub = pair.sub.subscribe_polled("t/poll/*")
    _ready_polled(pair, sub, "t/poll/probe")
    sub.drain()
    payloads = [b"%d" % i for i in range(100)] + [bytes(range(256)), b"", b"\x00" * 50_000]
    for i, p in enumerate(payloads):
        pair.pub.put(f"t/poll/{i % 2}", p)
    pair.pub.put("t/poll/end", b"end")
    got = [(k, p) for k, p in _drain_until(sub, b"end") if not p.startswith(b"probe")]
    expected = [(f"t/poll/{i % 2}", p) for i, p in enumerate(payloads)]
    assert got == [*expected, ("t/poll/end", b"end")]
    assert sub.drain() == []  # drained: nothing twice


def test_polled_subscription_drops_its_oldest_when_full(pair: Pair) -> None:
    sub = pair.sub.subscribe_polled("t/ring", capacity=4)
    _ready_polled(pair, sub, "t/ring")
    # A handler on the same key says when the last sample is in: the session fills the ring
    # in the same pass that queues the sample for the handler's thread.
    seen = Inbox()
    pair.sub.subscribe("t/ring", seen)
    pair.ready(seen, "t/ring")
    sub.drain()
    for i in range(10):
        pair.pub.put("t/ring", b"%d" % i)
    assert seen.wait_payload(b"9")
    assert [p for _, p in _drain_until(sub, b"9")] == [b"6", b"7", b"8", b"9"]


def test_polled_subscription_close_and_capacity(pair: Pair) -> None:
    sub = pair.sub.subscribe_polled("t/pc")
    _ready_polled(pair, sub, "t/pc")
    pair.pub.put("t/pc", b"kept")
    sub.close()
    sub.close()  # idempotent
    pair.pub.put("t/pc", b"after")
    assert sub.drain() == []
    with pytest.raises(ValueError, match="capacity"):
        pair.sub.subscribe_polled("t/pc", capacity=0)
    pair.sub.close()
    with pytest.raises(TransportError):
        pair.sub.subscribe_polled("t/pc")
