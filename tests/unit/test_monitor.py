"""SwarmMonitor over a MemoryBus: rows from truth messages, radio counters, rejects, health."""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import msgpack
import pytest

from swarmnet.config import load_scenario
from swarmnet.dashboard import monitor
from swarmnet.dashboard import snapshot as shown
from swarmnet.dashboard.monitor import SwarmMonitor
from swarmnet.dashboard.radio_stats import parse_radio_stats
from swarmnet.dashboard.snapshot import Snapshot, UavRow
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.base import Handler
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RADIO_ID, TruthState

RUN = "t1"


class FakeClock:
    """Monotonic time the test moves by hand."""

    def __init__(self, t: float = 1000.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def truth(uav: int, seq: int = 0, **kw: object) -> TruthState:
    base: dict[str, object] = {
        "position": (float(uav), 2.0 * uav, 5.0),
        "velocity": (3.0, 4.0, 0.0),
        "neighbours": 2,
        "nearest_neighbour_m": 2.75,
        "nearest_obstacle_m": 7.5,
        "neighbour_age_s": 0.12,
        "health": "ok",
    }
    base.update(kw)
    return TruthState(uav, seq, 0.1 * seq, **base)  # type: ignore[arg-type]


def put_truth(bus: MemoryBus, msg: TruthState) -> None:
    bus.put(keys.truth(RUN, msg.uav_id), codec.encode(msg))


def row(snap: Snapshot, uav: int) -> UavRow:
    (found,) = [r for r in snap.uavs if r.uav_id == uav]
    return found


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def bus() -> MemoryBus:
    return MemoryBus()


def test_rows_from_truth_messages(bus: MemoryBus, clock: FakeClock) -> None:
    mon = SwarmMonitor(bus, RUN, clock=clock)
    for uav in (2, 0, 1):
        put_truth(bus, truth(uav, seq=5))
    clock.t += 0.25
    snap = mon.snapshot(clock())
    assert [r.uav_id for r in snap.uavs] == [0, 1, 2]
    r2 = row(snap, 2)
    assert r2.position == (2.0, 4.0, 5.0)
    assert r2.speed_mps == pytest.approx(5.0)
    assert (r2.neighbours, r2.nearest_neighbour_m, r2.nearest_obstacle_m) == (2, 2.75, 7.5)
    assert r2.neighbour_age_s == pytest.approx(0.12)
    assert r2.message_age_s == pytest.approx(0.25)
    assert (r2.health, r2.status, r2.stamp) == (shown.ALIVE, "ok", pytest.approx(0.5))
    assert snap.sim_time_s == pytest.approx(0.5)
    joined = shown.JOINED
    assert [(e.kind, e.uav_id) for e in snap.events] == [(joined, 2), (joined, 0), (joined, 1)]
    assert not snap.liveliness and snap.rejected_total == 0


def test_newest_message_wins_and_optional_fields_stay_unknown(
    bus: MemoryBus, clock: FakeClock
) -> None:
    mon = SwarmMonitor(bus, RUN, clock=clock)
    put_truth(bus, truth(0, seq=1))
    put_truth(
        bus,
        TruthState(0, 2, 0.2, (9.0, 9.0, 9.0), (0.0, 0.0, 0.0)),
    )
    r = row(mon.snapshot(clock()), 0)
    assert r.position == (9.0, 9.0, 9.0)
    assert r.neighbours is None and r.nearest_obstacle_m is None and r.status is None


def test_scenario_uavs_wait_until_heard(bus: MemoryBus, clock: FakeClock) -> None:
    scenario = load_scenario("worlds/cylinder_planar_5.toml")
    mon = SwarmMonitor(bus, RUN, scenario, clock=clock)
    put_truth(bus, truth(scenario.uav_ids[0]))
    snap = mon.snapshot(clock())
    assert [r.uav_id for r in snap.uavs] == list(scenario.uav_ids)
    assert snap.count(shown.WAITING) == len(scenario.uav_ids) - 1 and snap.count(shown.ALIVE) == 1
    assert row(snap, scenario.uav_ids[1]).position is None
    assert snap.obstacles == scenario.obstacles and len(snap.obstacles) >= 1
    assert scenario.goal is not None and snap.goal == scenario.goal.position
    assert snap.scenario == scenario.name and snap.uav_radius_m == scenario.uav_radius_m


def test_garbage_and_spoofed_truth_are_counted_and_logged(bus: MemoryBus, clock: FakeClock) -> None:
    mon = SwarmMonitor(bus, RUN, clock=clock)
    put_truth(bus, truth(1))
    key3 = keys.truth(RUN, 3)
    bus.put(key3, b"\x00garbage")
    bus.put(key3, b"\xc1\xc1")  # msgpack's never-used byte: malformed again
    bus.put(key3, codec.encode(truth(4)))  # uav 4 speaking on uav 3's key
    bus.put(key3, codec.encode(TruthState(3, 0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))))
    snap = mon.snapshot(clock())
    assert dict(snap.rejected) == {validate.MALFORMED: 2, validate.SENDER: 1}
    assert snap.rejected_total == 3
    rejected = [e for e in snap.events if e.kind == shown.REJECTED]
    # Identical rejects coalesce into one line with a count; another reason gets its own.
    assert [(e.uav_id, e.count) for e in rejected] == [(3, 2), (3, 1)]
    assert validate.MALFORMED in rejected[0].detail and key3 in rejected[0].detail
    assert validate.SENDER in rejected[1].detail
    # The bad payloads never became rows; the good one for uav 3 did, and uav 4 is unknown.
    assert [r.uav_id for r in snap.uavs] == [1, 3]


def test_staleness_and_loss_by_message_age(bus: MemoryBus, clock: FakeClock) -> None:
    mon = SwarmMonitor(bus, RUN, clock=clock, stale_after_s=1.0, lost_after_s=5.0)
    put_truth(bus, truth(0))
    start = clock.t
    assert row(mon.snapshot(start + 0.9), 0).health == shown.ALIVE
    assert row(mon.snapshot(start + 1.5), 0).health == shown.STALE
    assert row(mon.snapshot(start + 4.9), 0).health == shown.STALE
    snap = mon.snapshot(start + 7.0)
    assert row(snap, 0).health == shown.LOST
    assert row(snap, 0).message_age_s == pytest.approx(7.0)
    lost = [e for e in snap.events if e.kind == shown.LEFT]
    assert len(lost) == 1 and lost[0].uav_id == 0
    assert lost[0].t == pytest.approx(5.0)  # when the silence crossed the limit
    # Looking again does not log the loss twice; a new message brings it back.
    assert len([e for e in mon.snapshot(start + 8.0).events if e.kind == shown.LEFT]) == 1
    clock.t = start + 9.0
    put_truth(bus, truth(0, seq=1))
    snap = mon.snapshot(start + 9.1)
    assert row(snap, 0).health == shown.ALIVE
    assert snap.events[-1].kind == shown.BACK and snap.events[-1].uav_id == 0


def test_radio_stats_payloads(bus: MemoryBus, clock: FakeClock) -> None:
    mon = SwarmMonitor(bus, RUN, clock=clock)
    assert mon.snapshot(clock()).radio == ()
    stats = {"sent": 120, "delivered": 800, "dropped_range": 7, "rejected": 0}
    bus.put(keys.radio_stats(RUN), msgpack.packb(stats))
    clock.t += 0.5
    snap = mon.snapshot(clock())
    assert dict(snap.radio) == stats
    assert [name for name, _ in snap.radio] == list(stats)  # the radio's order
    assert snap.radio_age_s == pytest.approx(0.5)
    bus.put(keys.radio_stats(RUN), json.dumps({"counters": {"sent": 121}}).encode())
    assert dict(mon.snapshot(clock()).radio) == {"sent": 121}
    bus.put(keys.radio_stats(RUN), b"\xff not a map")
    snap = mon.snapshot(clock())
    assert dict(snap.radio) == {"sent": 121}  # the last good counters stay
    assert dict(snap.rejected) == {validate.MALFORMED: 1}
    assert snap.events[-1].kind == shown.REJECTED and snap.events[-1].uav_id is None


def test_parse_radio_stats_formats() -> None:
    # The runtime's RadioStats wire form: header, counters under "c", rejects under "r".
    rstats = {
        "v": 1,
        "k": "rstats",
        "src": RADIO_ID,
        "seq": 3,
        "t": 1.5,
        "c": {"sent": 10, "delivered": 9},
        "r": {"malformed": 2, "sender": 1},
        "fin": False,
    }
    assert parse_radio_stats(msgpack.packb(rstats)) == {"sent": 10, "delivered": 9, "rejected": 3}
    flat = {"v": 1, "seq": 2, "sent": 5, "ok": True, "name": "x", "bad": float("nan")}
    assert parse_radio_stats(msgpack.packb(flat)) == {"sent": 5}
    assert parse_radio_stats(msgpack.packb([1, 2])) is None
    assert parse_radio_stats(b"") is None


@dataclass
class LivelinessBus:
    """A MemoryBus plus ``subscribe_alive``, the one extra a ZenohBus offers the monitor."""

    inner: MemoryBus = field(default_factory=MemoryBus)
    alive_handlers: list[tuple[Callable[[str], None], Callable[[str], None]]] = field(
        default_factory=list
    )

    def put(self, key: str, payload: bytes) -> None:
        self.inner.put(key, payload)

    def subscribe(self, key_expr: str, handler: Handler) -> object:
        return self.inner.subscribe(key_expr, handler)

    def close(self) -> None:
        self.inner.close()

    def subscribe_alive(
        self, key_expr: str, on_alive: Callable[[str], None], on_gone: Callable[[str], None]
    ) -> _Closer:
        assert key_expr == keys.all_alive(RUN)
        self.alive_handlers.append((on_alive, on_gone))
        return _Closer(self.alive_handlers, (on_alive, on_gone))

    def token(self, uav: int, present: bool) -> None:
        for on_alive, on_gone in list(self.alive_handlers):
            (on_alive if present else on_gone)(keys.alive(RUN, uav))


@dataclass
class _Closer:
    handlers: list[tuple[Callable[[str], None], Callable[[str], None]]]
    entry: tuple[Callable[[str], None], Callable[[str], None]]

    def close(self) -> None:
        if self.entry in self.handlers:
            self.handlers.remove(self.entry)


def test_liveliness_decides_lost_and_frozen(clock: FakeClock) -> None:
    bus = LivelinessBus()
    mon = SwarmMonitor(bus, RUN, clock=clock)  # type: ignore[arg-type]
    assert mon.snapshot(clock()).liveliness
    bus.token(0, True)
    bus.token(1, True)
    assert [r.health for r in mon.snapshot(clock()).uavs] == [shown.WAITING, shown.WAITING]
    bus.put(keys.truth(RUN, 0), codec.encode(truth(0)))
    bus.put(keys.truth(RUN, 1), codec.encode(truth(1)))
    # uav 0 dies: its token goes at once, whatever the age of its data.
    bus.token(0, False)
    snap = mon.snapshot(clock())
    assert row(snap, 0).health == shown.LOST and row(snap, 1).health == shown.ALIVE
    # uav 1 freezes: data stops but the token stays (until Zenoh's lease): stale, not lost.
    assert row(mon.snapshot(clock() + 60.0), 1).health == shown.STALE
    kinds = [(e.kind, e.uav_id) for e in mon.snapshot(clock()).events]
    assert kinds == [(shown.JOINED, 0), (shown.JOINED, 1), (shown.LEFT, 0)]
    bus.token(0, True)
    assert mon.snapshot(clock()).events[-1].kind == shown.BACK
    mon.close()
    assert bus.alive_handlers == []


def test_close_stops_updates(bus: MemoryBus, clock: FakeClock) -> None:
    with SwarmMonitor(bus, RUN, clock=clock) as mon:
        put_truth(bus, truth(0))
    put_truth(bus, truth(1))
    bus.put(keys.truth(RUN, 2), b"garbage")
    snap = mon.snapshot(clock())
    assert [r.uav_id for r in snap.uavs] == [0] and snap.rejected_total == 0


def test_handlers_on_other_threads_while_snapshotting(clock: FakeClock) -> None:
    bus = LivelinessBus()
    mon = SwarmMonitor(bus, RUN, clock=clock)  # type: ignore[arg-type]
    payloads = {uav: [codec.encode(truth(uav, seq)) for seq in range(300)] for uav in range(4)}
    errors: list[BaseException] = []

    def feed(uav: int) -> None:
        try:
            for i, p in enumerate(payloads[uav]):
                bus.put(keys.truth(RUN, uav), p)
                if i % 50 == 0:
                    bus.put(keys.truth(RUN, uav), b"junk")
                    bus.token(uav, i % 100 == 0)
        except BaseException as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=feed, args=(u,)) for u in payloads]
    for t in threads:
        t.start()
    while any(t.is_alive() for t in threads):
        mon.snapshot(clock())
    for t in threads:
        t.join(timeout=10)
    assert not errors
    snap = mon.snapshot(clock())
    assert [r.stamp for r in snap.uavs] == [pytest.approx(29.9)] * 4
    assert snap.rejected_total == 4 * 6


def test_rejects_bad_thresholds(bus: MemoryBus) -> None:
    with pytest.raises(ValueError, match="stale_after_s"):
        SwarmMonitor(bus, RUN, stale_after_s=5.0, lost_after_s=1.0)
    with pytest.raises(ValueError, match="run id"):
        SwarmMonitor(bus, "bad/run")


def test_goal_arrivals_and_stall_from_truth(bus: MemoryBus, clock: FakeClock) -> None:
    """The snapshot's goal line: who has arrived, and how long the swarm has not progressed."""
    scenario = load_scenario("worlds/nav_planar_5.toml")
    goal, tol = scenario.goal.position, scenario.goal.tolerance_m  # type: ignore[union-attr]
    mon = SwarmMonitor(bus, RUN, scenario, clock=clock)
    far = (goal[0] - 30.0, goal[1], goal[2])
    # 20 s of every UAV hovering 30 m from the goal, then all but UAV 0 jump to it.
    for seq in range(1, 201):
        for uid in scenario.uav_ids:
            put_truth(bus, truth(uid, seq, position=far))
    snap = mon.snapshot()
    assert snap.arrived == 0 and snap.all_arrived_at_s is None
    assert snap.stall_s == pytest.approx(19.9) and snap.longest_stall_s == pytest.approx(19.9)
    for seq in range(201, 211):
        for uid in scenario.uav_ids:
            at = far if uid == scenario.uav_ids[0] else goal
            put_truth(bus, truth(uid, seq, position=at))
    snap = mon.snapshot()
    assert snap.arrived == len(scenario.uav_ids) - 1 and snap.all_arrived_at_s is None
    assert snap.stall_s < 1.0  # the centroid moved 24 m closer
    put_truth(bus, truth(scenario.uav_ids[0], 211, position=(goal[0] - tol / 2, *goal[1:])))
    snap = mon.snapshot()
    assert snap.arrived == len(scenario.uav_ids) and snap.all_arrived_at_s == pytest.approx(21.1)
    # Progress is seen at the loop after the jump: the centroid lags a loop (_watch_goal).
    assert snap.stall_s == 0.0 and snap.longest_stall_s == pytest.approx(20.0, abs=0.15)
    mon.close()


def test_a_uav_that_flew_the_last_loop_is_done_not_lost(clock: FakeClock) -> None:
    scenario = load_scenario("worlds/nav_planar_5.toml", duration_s=1.0)
    bus = LivelinessBus()
    mon = SwarmMonitor(bus, RUN, scenario, clock=clock)  # type: ignore[arg-type]
    last = scenario.loops - 1
    finisher, casualty = scenario.uav_ids[0], scenario.uav_ids[1]
    for uid in (finisher, casualty):
        bus.token(uid, True)
    bus.put(keys.truth(RUN, finisher), codec.encode(truth(finisher, last)))
    bus.put(keys.truth(RUN, casualty), codec.encode(truth(casualty, last - 3)))
    # The end of the run: every process exits, every token goes, nothing is heard any more.
    bus.token(finisher, False)
    bus.token(casualty, False)
    clock.t += 60.0
    snap = mon.snapshot(clock())
    assert row(snap, finisher).health == shown.DONE
    assert row(snap, casualty).health == shown.LOST  # gone before its last loop: that is a loss
    kinds = [(e.kind, e.uav_id) for e in snap.events]
    assert (shown.FINISHED, finisher) in kinds and (shown.LEFT, finisher) not in kinds
    assert (shown.LEFT, casualty) in kinds
    assert snap.count(shown.DONE) == 1


def test_a_token_gone_before_the_last_truth_arrives_is_the_end_not_a_loss(
    clock: FakeClock,
) -> None:
    """The end of a real run: the UAV's token (liveliness) can overtake its last truth
    messages; it is done, with no lost/back in the log. One whose last loops never come is
    still lost, once silent for ``lost_after_s``; one that goes earlier is lost at once."""
    scenario = load_scenario("worlds/nav_planar_5.toml", duration_s=10.0)
    bus = LivelinessBus()
    mon = SwarmMonitor(bus, RUN, scenario, clock=clock)  # type: ignore[arg-type]
    last = scenario.loops - 1
    finisher, silent, early = scenario.uav_ids[:3]
    for uid in (finisher, silent, early):
        bus.token(uid, True)
    for uid, loop in ((finisher, last - 2), (silent, last - 2), (early, last - 20)):
        bus.put(keys.truth(RUN, uid), codec.encode(truth(uid, loop)))
    for uid in (finisher, silent, early):
        bus.token(uid, False)
    snap = mon.snapshot(clock())
    assert row(snap, early).health == shown.LOST  # 2 s before the end: a loss at once
    assert row(snap, finisher).health != shown.LOST and row(snap, silent).health != shown.LOST
    clock.t += 0.05
    for loop in (last - 1, last):
        bus.put(keys.truth(RUN, finisher), codec.encode(truth(finisher, loop)))
    clock.t += 10.0
    snap = mon.snapshot(clock())
    assert row(snap, finisher).health == shown.DONE
    assert row(snap, silent).health == shown.LOST
    kinds = [(e.kind, e.uav_id) for e in snap.events]
    assert (shown.FINISHED, finisher) in kinds
    assert (shown.LEFT, finisher) not in kinds and (shown.BACK, finisher) not in kinds
    assert (shown.LEFT, silent) in kinds and (shown.LEFT, early) in kinds


def test_the_names_that_moved_out_of_monitor_still_import_from_it() -> None:
    moved = {n: getattr(shown, n) for n in shown.__all__} | {"parse_radio_stats": parse_radio_stats}
    for name, value in moved.items():
        assert getattr(monitor, name) is value, name
    with pytest.raises(AttributeError, match="no_such_name"):
        _ = monitor.no_such_name  # type: ignore[attr-defined]
