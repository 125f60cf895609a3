"""One batch a loop: the send-ahead relay with ``coalesce`` (``swarmnet.radio.coalesce``).

The claims: with no configured delay (every entry late when decided) each receiver gets what
it would have got tick by tick, in one batch a loop put at the last tick before its step
phase minus the lead; an entry that can still be on time (a configured delay) is put at the
tick that decided it, as without coalescing; a receiver given a heartbeat gets what is held.
"""

from __future__ import annotations

import math

import pytest

from swarmnet.core.types import Odometry
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.coalesce import OneBatchPerLoop
from swarmnet.radio.params import DelayParams, RadioParams
from swarmnet.radio.relay import RadioRelay
from swarmnet.transport import keys
from swarmnet.transport.codec import decode, encode
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch, TxFrame

RUN = "r1"
DT, TICK = 0.1, 0.01
PHASES = {0: 0.032, 1: 0.041, 2: 0.049, 3: 0.037}


def test_next_step_and_put_time() -> None:
    rule = OneBatchPerLoop(DT, TICK, PHASES, lead_s=0.01)
    assert rule.next_step(0, 0.005) == pytest.approx(0.032)
    assert rule.next_step(0, 0.032) == pytest.approx(0.132)  # strictly after now
    assert rule.next_step(2, 0.055) == pytest.approx(0.149)
    assert rule.next_step(9, 0.055) == 0.055  # unknown receiver: at once
    assert rule.put_at(1, 0.005, on_time=False) == pytest.approx(0.041 - 0.02)
    assert rule.put_at(1, 0.005, on_time=True) == -math.inf
    with pytest.raises(ValueError, match="lead_s"):
        OneBatchPerLoop(DT, TICK, PHASES, lead_s=-1.0)


Got = dict[int, list[tuple[float, RxBatch]]]


def _fly(coalesce: bool, delay_s: float = 0.0, loops: int = 6) -> Got:
    """4 UAVs at 10 Hz whose frames reach the radio spread over a loop's first 25 ms (sender
    u's at ``t_k + 8 ms * u``), a relay ticking at 100 Hz half a tick off the loop times."""
    params = RadioParams(delay=DelayParams(base_s=delay_s))
    bus = MemoryBus()
    rule = OneBatchPerLoop(DT, TICK, PHASES, lead_s=0.01) if coalesce else None
    relay = RadioRelay(bus, RadioChannel(params, seed=3), RUN, send_ahead=True, coalesce=rule)
    relay.start()
    got: Got = {u: [] for u in PHASES}
    now = [0.0]
    for u in PHASES:
        bus.subscribe(
            keys.rx(RUN, u),
            lambda _k, p, u=u: got[u].append((now[0], decode(p, RxBatch))),  # type: ignore[misc]
        )
    for ms in range(loops * 100):
        t = ms / 1000
        now[0] = t
        k, into = divmod(ms, 100)
        for u in PHASES:
            if into == 8 * u:
                odom = Odometry(u, k, k * DT, (2.0 * u, 0.0, 5.0), (0.0, 0.0, 0.0))
                bus.put(keys.tx_odom(RUN, u), encode(TxFrame(odom, odom.position)))
        if ms % 10 == 5:
            relay.tick(t)
    relay.close()
    return got


def _entries(got: Got) -> dict[int, list[tuple[int, int, float]]]:
    return {
        u: sorted(
            (o.uav_id, o.seq, d)
            for _t, b in batches
            for o, d in zip(b.odometry, b.due, strict=True)
        )
        for u, batches in got.items()
    }


def test_late_entries_reach_each_receiver_once_a_loop_before_it_steps() -> None:
    tick_by_tick, coalesced = _fly(coalesce=False), _fly(coalesce=True)
    assert _entries(coalesced) == _entries(tick_by_tick)
    # 3 senders x 6 loops (less the first loop's from senders the radio had not heard yet).
    assert all(len(v) >= 3 * 5 for v in _entries(coalesced).values())
    for u, batches in coalesced.items():
        for put_at, batch in batches:
            k = math.floor(put_at / DT + 1e-9)
            step = k * DT + PHASES[u]
            if put_at > step:  # the previous loop's step had passed: this loop's is next
                step += DT
            assert step - 0.02 - 1e-9 <= put_at < step, (u, put_at, step)
            # Everything it carries was decided before, none of it after its step.
            assert all(o.stamp < put_at for o in batch.odometry)
        # At most two batches a loop (frames of a loop after the first put go in a second).
        assert len(batches) <= 2 * 6
    # Tick by tick, a receiver gets a batch in every tick in which a frame came in (2-3 a
    # loop here); the late-stepping ones now get one.
    assert [len(coalesced[u]) for u in PHASES] == [12, 6, 6, 6]
    assert [len(tick_by_tick[u]) for u in PHASES] == [12, 11, 16, 16]


def test_entries_that_can_be_on_time_are_put_at_once() -> None:
    tick_by_tick = _fly(coalesce=False, delay_s=0.05)
    coalesced = _fly(coalesce=True, delay_s=0.05)
    times = {u: [(t, b.odometry, b.due) for t, b in v] for u, v in tick_by_tick.items()}
    assert {u: [(t, b.odometry, b.due) for t, b in v] for u, v in coalesced.items()} == times


def _two_senders_heard_by_2(params: RadioParams) -> tuple[RadioRelay, list[RxBatch]]:
    """A coalescing relay on a MemoryBus with frames of UAVs 1 and 2 sent, and UAV 2's batches."""
    bus = MemoryBus()
    rule = OneBatchPerLoop(DT, TICK, PHASES, lead_s=0.01)
    relay = RadioRelay(bus, RadioChannel(params, seed=1), RUN, send_ahead=True, coalesce=rule)
    relay.start()
    got: list[RxBatch] = []
    bus.subscribe(keys.rx(RUN, 2), lambda _k, p: got.append(decode(p, RxBatch)))
    for u in (1, 2):
        odom = Odometry(u, 0, 0.0, (float(u), 0.0, 5.0), (0.0, 0.0, 0.0))
        bus.put(keys.tx_odom(RUN, u), encode(TxFrame(odom, odom.position)))
    return relay, got


def test_a_heartbeat_puts_what_is_held_and_quiet_names_who_needs_one() -> None:
    relay, got = _two_senders_heard_by_2(RadioParams())
    assert relay.quiet([1, 2, 3], since=0.0) == [1, 2, 3]
    relay.tick(0.005)  # receiver 2 steps at 0.049: held
    assert got == []
    relay.tick(0.006, always_deliver=[2])
    assert [o.uav_id for b in got for o in b.odometry] == [1]
    assert relay.quiet([1, 2, 3], since=0.0) == [1, 3]
    relay.forget(1)
    relay.tick(0.045)  # receiver 1 is forgotten; 2 has nothing more held
    assert len(got) == 1


def test_a_delayed_entry_late_only_because_the_tick_is_goes_at_once() -> None:
    # 50 ms of channel delay, decided by a radio tick 150 ms late: late, but not for good.
    relay, got = _two_senders_heard_by_2(RadioParams(delay=DelayParams(base_s=0.05)))
    relay.tick(0.2)  # receiver 2 steps next at 0.249: a zero-delay entry would wait
    assert [(o.uav_id, d) for b in got for o, d in zip(b.odometry, b.due, strict=True)] == [
        (1, pytest.approx(0.05))
    ]
