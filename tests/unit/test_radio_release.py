"""Sent-ahead delivery: the relay's ``send_ahead`` mode and the receiver's ``ReleaseQueue``.

The claim under test: a relay that sends every decision ahead with its delivery time, plus a
receiver that holds each entry until then, delivers exactly what a relay that puts each
delivery when it falls due would, at the same times, with one put per receiver per tick.
"""

from __future__ import annotations

import random
import struct
from typing import Any

import msgpack
import pytest

from swarmnet.core.types import Odometry
from swarmnet.radio import release
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import DelayParams, LossParams, QueueParams, RadioParams
from swarmnet.radio.relay import RadioRelay
from swarmnet.radio.release import ReleaseQueue
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.codec import Rejected, decode, encode
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RADIO_ID, RxBatch, TxFrame

RUN = "r1"


def _odom(uid: int, seq: int, t: float) -> Odometry:
    return Odometry(uid, seq, t, (float(uid), 0.0, 5.0), (0.0, 0.0, 0.0))


# ----------------------------------------------------------------------------- ReleaseQueue


def _push(q: ReleaseQueue, batch: RxBatch, received: float) -> None:
    q.push(batch.odometry, batch.due, batch.seq, received)


def test_entries_are_held_until_their_time_then_released_earliest_first() -> None:
    q = ReleaseQueue()
    a, b, c = _odom(1, 0, 0.0), _odom(2, 0, 0.0), _odom(3, 0, 0.0)
    _push(q, RxBatch(7, 0, 0.005, (a, b, c), (0.050, 0.030, 0.040)), 0.006)
    assert len(q) == 3 and q.next_due() == pytest.approx(0.030)
    assert q.pop_due(0.0299) == []
    assert [r.odometry for r in q.pop_due(0.030)] == [b]
    got = q.pop_due(0.060)
    assert [r.odometry for r in got] == [c, a]
    assert [(r.due, r.received, r.batch_seq) for r in got] == [(0.040, 0.006, 0), (0.050, 0.006, 0)]
    assert q.next_due() is None and q.late == 0


def test_equal_times_keep_arrival_order_so_fifo_links_stay_fifo() -> None:
    q = ReleaseQueue()
    first = [_odom(1, s, 0.0) for s in range(3)]
    second = [_odom(1, s, 0.0) for s in range(3, 6)]
    _push(q, RxBatch(7, 0, 0.0, tuple(first), (0.05,) * 3), 0.001)
    _push(q, RxBatch(7, 1, 0.01, tuple(second), (0.05,) * 3), 0.011)
    assert [r.odometry.seq for r in q.pop_due(0.05)] == [0, 1, 2, 3, 4, 5]


def test_a_batch_without_times_is_released_on_arrival_and_late_entries_at_once() -> None:
    q = ReleaseQueue()
    _push(q, RxBatch(7, 0, 0.1, (_odom(1, 0, 0.0),)), 0.102)
    _push(q, RxBatch(7, 1, 0.1, (_odom(2, 0, 0.0),), (0.090,)), 0.103)
    assert q.late == 1  # due at 0.090, reached the process at 0.103
    assert [r.odometry.uav_id for r in q.pop_due(0.103)] == [2, 1]


def test_the_hold_is_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(release, "MAX_HELD", 4)
    q = ReleaseQueue()
    batch = tuple(_odom(1, s, 0.0) for s in range(6))
    _push(q, RxBatch(7, 0, 0.0, batch, (1.0,) * 6), 0.0)
    assert len(q) == 4 and q.overflow == 2
    assert [r.odometry.seq for r in q.pop_due(1.0)] == [0, 1, 2, 3]


# ----------------------------------------------------------------------------- wire format


def test_due_times_round_trip_and_match_the_row_encoder() -> None:
    odometry = (_odom(1, 3, 0.3), _odom(2, 3, 0.3))
    batch = RxBatch(5, 9, 0.305, odometry, (0.35, 0.36))
    payload = encode(batch)
    assert decode(payload, RxBatch) == batch
    rows = [codec.odometry_row(o) for o in odometry]
    assert codec.encode_rx_rows(5, 9, 0.305, rows, (0.35, 0.36)) == payload
    # Without times there is no "due" key at all.
    plain = encode(RxBatch(5, 9, 0.305, odometry))
    assert b"due" not in plain and decode(plain, RxBatch).due == ()


def _raw_rx(due: object) -> bytes:
    d: dict[str, Any] = {"v": codec.SCHEMA_VERSION, "k": "rx", "src": RADIO_ID, "seq": 0, "t": 0.1}
    d["dst"] = 5
    d["o"] = codec.odometry_row(_odom(1, 0, 0.0))
    d["due"] = due if not isinstance(due, list) else struct.pack(f"<{len(due)}d", *due)
    out: bytes = msgpack.packb(d, use_bin_type=True)
    return out


@pytest.mark.parametrize(
    ("due", "reason"),
    [
        ([0.1, 0.2], validate.RANGE),  # two times for one entry
        ([float("nan")], validate.NONFINITE),
        ([-1.0], validate.RANGE),
        ("soon", validate.TYPE),
        ((0.1,), validate.TYPE),  # an array of times (schema v1), not binary
        (b"\x00" * 7, validate.RANGE),  # not one float64
    ],
)
def test_bad_due_times_are_rejected_with_a_reason(due: object, reason: str) -> None:
    with pytest.raises(Rejected) as err:
        decode(_raw_rx(due), RxBatch)
    assert err.value.reason == reason
    with pytest.raises(Rejected):
        encode(RxBatch(5, 0, 0.1, (_odom(1, 0, 0.0),), (0.1, 0.2)))


# ----------------------------------------------------------------------------- relay


def _lossy_delayed_channel() -> RadioChannel:
    params = RadioParams(
        range_m=60.0,
        duplicate_p=0.1,
        loss=LossParams(iid_p=0.2),
        delay=DelayParams(base_s=0.05, jitter="uniform", jitter_s=0.02),
        queue=QueueParams(bitrate_bps=400_000.0, message_bytes=200, capacity=8),
    )
    return RadioChannel(params, seed=11)


Deliveries = dict[int, list[tuple[float, list[tuple[int, int]]]]]
"""Per receiver: (tick, [(sender, seq), ...]) whenever odometry reached the application."""


def _run_relay(send_ahead: bool) -> tuple[Deliveries, int]:
    """Fly 5 UAVs for 3 s of 10 Hz frames through a relay ticking at 1 kHz.

    Returns, per receiver, the (tick, entries) at which odometry reached the application,
    and the number of puts. With ``send_ahead`` the receiver side is a ``ReleaseQueue``
    released at every tick, as a realtime UAV does.
    """
    bus = MemoryBus()
    relay = RadioRelay(bus, _lossy_delayed_channel(), RUN, send_ahead=send_ahead)
    relay.start()
    uavs = range(5)
    queues = {u: ReleaseQueue() for u in uavs}
    now = [0.0]
    got: Deliveries = {u: [] for u in uavs}

    def on_rx(uid: int, payload: bytes) -> None:
        batch = decode(payload, RxBatch)
        assert bool(batch.due) == send_ahead
        _push(queues[uid], batch, now[0])

    for u in uavs:
        bus.subscribe(keys.rx(RUN, u), lambda _k, p, u=u: on_rx(u, p))  # type: ignore[misc]
    puts = 0
    for ms in range(3000):
        t = ms / 1000
        now[0] = t
        if ms % 100 == 0:
            for u in uavs:
                odom = Odometry(u, ms // 100, t, (8.0 * u, 0.0, 5.0), (0.0, 0.0, 0.0))
                bus.put(keys.tx_odom(RUN, u), encode(TxFrame(odom, odom.position)))
        puts += relay.tick(t)
        for u in uavs:
            released = queues[u].pop_due(t)
            if released:
                got[u].append((t, [(r.odometry.uav_id, r.odometry.seq) for r in released]))
    return got, puts


def test_send_ahead_plus_release_delivers_what_the_radio_would_at_the_same_times() -> None:
    at_radio, puts_at_radio = _run_relay(send_ahead=False)
    ahead, puts_ahead = _run_relay(send_ahead=True)
    assert ahead == at_radio
    delivered = sum(len(e) for per in ahead.values() for _t, e in per)
    assert delivered > 450  # 5 x 4 links x 30 frames x (1 - 0.2 loss) = 480, plus duplicates
    # One put per receiver per tick that decided something: 30 frame ticks x 5 receivers.
    assert puts_ahead <= 30 * 5 < puts_at_radio


def test_a_tick_with_more_than_a_batch_splits_it() -> None:
    bus = MemoryBus()
    relay = RadioRelay(bus, RadioChannel(RadioParams(), seed=1), RUN, send_ahead=True)
    relay.start()
    got: list[RxBatch] = []
    bus.subscribe(keys.rx(RUN, 2), lambda _k, p: got.append(decode(p, RxBatch)))
    frames = [_odom(1, s, 0.0) for s in range(validate.MAX_BATCH + 76)] + [_odom(2, 0, 0.0)]
    for odom in frames:
        bus.put(keys.tx_odom(RUN, odom.uav_id), encode(TxFrame(odom, odom.position)))
    relay.tick(0.005)
    assert [len(b.odometry) for b in got] == [validate.MAX_BATCH, 76]
    assert [o.seq for b in got for o in b.odometry] == list(range(validate.MAX_BATCH + 76))
    assert all(len(b.due) == len(b.odometry) for b in got)


def test_entries_due_on_arrival_come_out_in_the_heaps_order_among_held_ones() -> None:
    # Late entries skip the heap (``_ready``); what comes out must still be every entry due
    # by ``now`` in (due, arrival) order, as from one heap.
    rng = random.Random(7)
    q = ReleaseQueue()
    model: list[tuple[float, int, Odometry]] = []
    arrival = 0
    now = 0.0
    for step in range(400):
        now += rng.uniform(0.0, 0.01)
        entries = [_odom(rng.randrange(5), step, now) for _ in range(rng.randrange(4))]
        due = tuple(now + rng.choice((-0.02, -0.005, 0.0, 0.004, 0.03)) for _ in entries)
        q.push(entries, due, step, now)
        for o, at in zip(entries, due, strict=True):
            model.append((at, arrival, o))
            arrival += 1
        asked = now + rng.choice((-0.01, 0.0, 0.002))  # sometimes earlier than the arrival
        got = [(r.due, r.odometry) for r in q.pop_due(asked)]
        want = sorted(e for e in model if e[0] <= asked + release.RELEASE_SLACK_S)
        model = [e for e in model if e[0] > asked + release.RELEASE_SLACK_S]
        assert got == [(at, o) for at, _i, o in want]
        assert len(q) == len(model)
        assert q.next_due() == (min(e[0] for e in model) if model else None)
    assert q.late > 0
