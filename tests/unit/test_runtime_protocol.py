"""The runtime's pure parts, without processes: clocks, lockstep state machines, timing
histograms, the wire additions (codec/keys) and the relay's lockstep options."""

from __future__ import annotations

import math
import random

import pytest

from swarmnet.core.types import Odometry
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import RadioParams
from swarmnet.radio.relay import RadioRelay
from swarmnet.runtime.clock import FrameGate, LockstepClock, MockClock, RealtimeClock, TickAuthority
from swarmnet.runtime.timing import (
    AGE_BIN_EDGES_MS,
    AgeHistogram,
    LoopTiming,
    age_bin,
    run_timing,
)
from swarmnet.transport import keys, validate
from swarmnet.transport.base import key_matches
from swarmnet.transport.codec import Rejected, check_sender, decode, encode
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import (
    MAX_UAV_ID,
    ClockTick,
    RadioStats,
    RunEvent,
    RxBatch,
    TruthState,
    TxFrame,
    UavStats,
)
from swarmnet.transport.rejects import RejectCounter

# ----------------------------------------------------------------------------- clocks


def test_realtime_clock_counts_from_the_epoch_on_the_monotonic_clock() -> None:
    mono, wall = [100.0], [1_000_000.0]
    clock = RealtimeClock(monotonic=lambda: mono[0], wall=lambda: wall[0])
    clock.start(1_000_002.0)  # epoch 2 s ahead
    assert clock.now() == pytest.approx(-2.0)
    assert clock.sleep_time(0.0) == pytest.approx(2.0)
    mono[0] += 2.5
    wall[0] += 3600.0  # an NTP step must not move simulated time
    assert clock.now() == pytest.approx(0.5)
    assert clock.sleep_time(0.4) == 0.0
    assert clock.epoch == pytest.approx(1_000_002.0)


def test_lockstep_clock_moves_only_forward_and_waits_for_messages() -> None:
    clock = LockstepClock()
    assert clock.sleep_time(0.1) == math.inf
    clock.advance(0.1)
    assert clock.now() == 0.1 and clock.sleep_time(0.1) == 0.0
    with pytest.raises(ValueError):
        clock.advance(0.05)


def test_mock_clock_jumps() -> None:
    clock = MockClock()
    assert clock.sleep_time(1.0) == 1.0
    clock.jump(0.75)
    assert clock.sleep_time(1.0) == pytest.approx(0.25)
    with pytest.raises(ValueError):
        clock.jump(-1)


# ----------------------------------------------------------------------------- authority


def test_authority_advances_once_every_live_uav_acked() -> None:
    auth = TickAuthority((1, 2, 3), loops=3, dt=0.1, timeout_s=2.0)
    first = auth.start(0.0).publish
    assert first == [ClockTick(0, 0.0, live=(1, 2, 3))]
    assert auth.on_ack(1, 0, 0.01).publish == []
    assert auth.on_ack(1, 0, 0.01).publish == []  # duplicate
    assert auth.on_ack(2, 5, 0.01).publish == []  # wrong tick
    assert auth.on_ack(2, 0, 0.01).publish == []
    step = auth.on_ack(3, 0, 0.02)
    assert step.publish == [ClockTick(1, 0.1, live=(1, 2, 3))]
    for k in (1, 2):
        for uid in (1, 2, 3):
            step = auth.on_ack(uid, k, 0.1 * k)
    assert step.publish == [] and auth.done


def test_tick_times_are_exactly_k_dt_like_swarm_sim() -> None:
    dt = 1.0 / 10.0
    auth = TickAuthority((0,), loops=1000, dt=dt, timeout_s=1.0)
    assert all(auth.time_of(k) == k * dt for k in range(1000))


def test_a_silent_uav_is_dropped_after_the_timeout_and_the_tick_reissued() -> None:
    auth = TickAuthority((1, 2, 3), loops=5, dt=0.1, timeout_s=2.0)
    auth.start(0.0)
    auth.on_ack(1, 0, 0.1)
    assert auth.poll(1.9).publish == []  # not yet
    step = auth.poll(2.1)
    # 2 and 3 silent: both dropped; 1 has acked already, so the run moves on.
    assert step.dead == [2, 3]
    assert step.publish == [ClockTick(1, 0.1, live=(1,))]


def test_a_uav_frozen_before_its_broadcast_is_told_from_those_waiting_for_the_radio() -> None:
    auth = TickAuthority((1, 2, 3), loops=5, dt=0.1, timeout_s=2.0)
    auth.start(0.0)
    auth.on_frame(1, 0.0)
    auth.on_frame(2, 0.0)
    auth.on_frame(3, 0.7)  # not this tick's frame
    # Nobody acked: 1 and 2 wait for their batch, the radio waits for 3's frame.
    step = auth.poll(2.5)
    assert step.dead == [3]
    assert step.publish == [ClockTick(0, 0.0, live=(1, 2))]
    # Frozen after its broadcast: dropped at the next timeout, as the radio has ticked.
    auth.on_ack(1, 0, 2.6)
    step = auth.poll(4.6)
    assert step.dead == [2]
    assert step.publish == [ClockTick(1, 0.1, live=(1,))]


def test_drop_mid_tick_reissues_the_same_tick_for_the_radio() -> None:
    auth = TickAuthority((1, 2, 3), loops=5, dt=0.1, timeout_s=2.0)
    auth.start(0.0)
    auth.on_ack(1, 0, 0.1)
    step = auth.drop(3, 0.2)  # its token vanished; 2 is still waiting for its batch
    assert step.dead == [3]
    assert step.publish == [ClockTick(0, 0.0, live=(1, 2))]
    assert auth.on_ack(3, 0, 0.3).publish == []  # a dropped UAV's ack counts for nothing
    assert auth.on_ack(2, 0, 0.3).publish == [ClockTick(1, 0.1, live=(1, 2))]
    assert auth.dead == [3]


def test_authority_is_done_when_everyone_is_dead() -> None:
    auth = TickAuthority((1,), loops=5, dt=0.1, timeout_s=1.0)
    auth.start(0.0)
    step = auth.poll(5.0)
    assert step.dead == [1] and auth.done and step.publish == []


# ----------------------------------------------------------------------------- gate


def test_gate_waits_for_a_frame_from_every_listed_uav() -> None:
    gate = FrameGate()
    gate.on_frame(1, 0.0)  # a frame may arrive before the tick itself
    gate.on_tick(ClockTick(0, 0.0, live=(1, 2)))
    assert gate.ready() is None
    gate.on_frame(2, 0.1)  # wrong stamp (a later tick's) does not count
    assert gate.ready() is None
    gate.on_frame(2, 0.0)
    tick = gate.ready()
    assert tick is not None and tick.tick == 0
    gate.mark_decided(tick)
    assert gate.ready() is None
    gate.on_tick(ClockTick(0, 0.0, live=(1,)))  # a late re-issue of a decided tick
    assert gate.pending is None


def test_gate_takes_a_reissued_tick_with_fewer_uavs() -> None:
    gate = FrameGate()
    gate.on_tick(ClockTick(3, 0.3, live=(1, 2)))
    gate.on_frame(1, 0.3)
    assert gate.ready() is None
    gate.on_tick(ClockTick(3, 0.3, live=(1,)))
    assert gate.ready() == ClockTick(3, 0.3, live=(1,))


# ----------------------------------------------------------------------------- timing


def test_age_bins_hold_their_values() -> None:
    for age in (0.0, 0.009, 0.01, 0.5, 3.3, 12.0, 99.9, 1e4, 1e6, -1.0, math.nan):
        i = age_bin(age)
        lo = 0.0 if i == 0 else AGE_BIN_EDGES_MS[i - 1]
        hi = math.inf if i >= len(AGE_BIN_EDGES_MS) else AGE_BIN_EDGES_MS[i]
        if math.isfinite(age) and age >= 0.01:
            assert lo <= age < hi, (age, i)
        else:
            assert i == 0


def test_loop_timing_bins_every_age_as_age_bin_does() -> None:
    rng = random.Random(5)
    ages = [rng.lognormvariate(0.0, 5.0) for _ in range(20_000)]
    ages += [*AGE_BIN_EDGES_MS, -1.0, 0.0, 0.00999, math.nan, math.inf, 1e5, 1e9]
    timing, hist = LoopTiming(), AgeHistogram()
    timing.heard(ages)
    for age in ages:
        hist.add(age)
    assert timing.ages.counts == hist.counts
    assert timing.ages.total == len(ages) and timing.ages.counts[-1] >= 2  # inf, 1e9


def test_histogram_percentiles_within_a_bin_width() -> None:
    hist = AgeHistogram()
    for k in range(1, 1001):
        hist.add(k * 0.01)  # 0.01 .. 10 ms uniformly
    p50, p99 = hist.percentile(50), hist.percentile(99)
    assert p50 is not None and p99 is not None
    assert p50 == pytest.approx(5.0, rel=0.11)
    assert p99 == pytest.approx(9.9, rel=0.11)
    assert AgeHistogram().percentile(50) is None


def test_run_timing_sums_the_uavs() -> None:
    hist = AgeHistogram()
    hist.add(2.0)
    a = UavStats(0, 0, 1.0, pid=10, loops=100, overruns=1, age_hist=tuple(hist.counts))
    b = UavStats(1, 0, 1.0, pid=11, loops=100, overruns=0, age_hist=tuple(hist.counts))
    timing = run_timing([a, b])
    assert timing["loop_overrun_ratio"] == pytest.approx(0.005)
    assert timing["odom_samples"] == 2
    assert timing["odom_age_p50_ms"] == pytest.approx(2.0, rel=0.11)


# ----------------------------------------------------------------------------- wire additions

ODOM = Odometry(3, 41, 12.5, (1.0, -2.0, 3.5), (0.5, 0.0, -0.25))
NEW_MESSAGES = [
    ClockTick(4, 0.4, live=(0, 1, 7)),
    ClockTick(0, 0.0, epoch=1.7e9),
    TruthState(
        3,
        4,
        0.5,
        (1.0, 2.0, 3.0),
        (0.0, 1.0, 0.0),
        odom_position=(1.1, 2.0, 2.9),
        neighbour_ids=(0, 1),
    ),  # fmt: skip
    UavStats(3, 2, 1.5, pid=1234, loops=15, overruns=1, age_hist=(0, 3, 4), rejected=2),
    UavStats(3, 3, 9.0, pid=1234, loops=90, overruns=1, final=True),
    RadioStats(5, 5.0, counters=(("delivered", 10), ("sent", 12)), rejects=(("range", 1),)),
    RunEvent(0, 7.0, "lost", 2, "process killed by SIGKILL"),
    RunEvent(1, 8.0, "exited", None, "radio exit 4"),
]


@pytest.mark.parametrize("msg", NEW_MESSAGES, ids=lambda m: type(m).__name__)
def test_new_messages_round_trip(msg: object) -> None:
    assert decode(encode(msg)) == msg  # type: ignore[arg-type]


def test_new_messages_validate() -> None:
    with pytest.raises(Rejected) as info:
        encode(ClockTick(0, 0.0, live=(1, MAX_UAV_ID + 1)))
    assert info.value.reason == validate.SENDER
    with pytest.raises(Rejected):
        encode(UavStats(3, 0, 0.0, pid=-1, loops=0, overruns=0))
    with pytest.raises(Rejected) as info:
        encode(RunEvent(0, 0.0, "x" * 65, None))
    assert info.value.reason == validate.OVERSIZE


def test_infrastructure_messages_only_on_run_wide_keys() -> None:
    run = "r1"
    check_sender(keys.radio_stats(run), RadioStats(0, 0.0, ()))
    check_sender(keys.events(run), RunEvent(0, 0.0, "lost", 1))
    check_sender(keys.uav_stats(run, 3), UavStats(3, 0, 0.0, pid=1, loops=0, overruns=0))
    rejects = RejectCounter()
    spoof = encode(UavStats(4, 0, 0.0, pid=1, loops=0, overruns=0))
    assert rejects.decode(keys.uav_stats(run, 3), spoof, UavStats) is None
    event = encode(RunEvent(0, 0.0, "lost", 1))
    assert rejects.decode(keys.truth(run, 1), event) is None
    assert rejects.snapshot() == {validate.SENDER: 2}


def test_service_tokens_stay_out_of_the_uav_pattern() -> None:
    key = keys.service_alive("r1", "radio")
    assert keys.parse_service(key) == "radio"
    assert keys.parse_uav(key) is None
    assert keys.token_name(key) == "radio"
    assert keys.token_name(keys.alive("r1", 7)) == "uav7"
    assert keys.token_name(keys.clock("r1")) is None
    assert not key_matches(keys.all_alive("r1"), key)
    assert key_matches(keys.all_service_alive("r1"), key)
    assert key_matches(keys.all_uav_stats("r1"), keys.uav_stats("r1", 12))
    with pytest.raises(ValueError):
        keys.service_alive("r1", "Radio/x")


# ----------------------------------------------------------------------------- relay options


def _relay(**kw: object) -> tuple[MemoryBus, RadioRelay, dict[int, list[RxBatch]]]:
    bus = MemoryBus()
    relay = RadioRelay(bus, RadioChannel(RadioParams(), 1), "r1", **kw)  # type: ignore[arg-type]
    relay.start()
    got: dict[int, list[RxBatch]] = {1: [], 2: [], 3: []}
    for uid in got:
        bus.subscribe(
            keys.rx("r1", uid),
            lambda _k, p, uid=uid: got[uid].append(decode(p, RxBatch)),  # type: ignore[misc]
        )
    return bus, relay, got


def _frame(uid: int, t: float) -> bytes:
    odom = Odometry(uid, int(t * 10), t, (float(uid), 0.0, 5.0), (0.0, 0.0, 0.0))
    return encode(TxFrame(odom, odom.position))


def test_relay_default_sends_no_empty_batches() -> None:
    bus, relay, got = _relay()
    bus.put(keys.tx_odom("r1", 1), _frame(1, 0.0))
    bus.put(keys.tx_odom("r1", 2), _frame(2, 0.0))
    relay.tick(0.0)
    relay.tick(0.1)  # nothing due: no puts at all
    assert [len(b.odometry) for b in got[1]] == [1]
    assert [len(b.odometry) for b in got[2]] == [1]
    assert got[3] == []  # never heard of (it never sent): nothing


def test_relay_always_deliver_and_on_frame() -> None:
    seen: list[int] = []
    bus, relay, got = _relay(on_frame=lambda f: seen.append(f.uav_id))
    bus.put(keys.tx_odom("r1", 1), _frame(1, 0.0))
    bus.put(keys.tx_odom("r1", 2), _frame(2, 0.0))
    assert seen == [1, 2]
    relay.tick(0.0, always_deliver=(1, 2, 3))
    relay.tick(0.1, always_deliver=(1, 2))
    assert [len(b.odometry) for b in got[1]] == [1, 0]  # an empty batch is the next cue
    assert [len(b.odometry) for b in got[2]] == [1, 0]
    assert [len(b.odometry) for b in got[3]] == [0]  # never heard of: empty batch anyway
