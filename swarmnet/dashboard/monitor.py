"""What the dashboard shows, gathered from a running swarm: ``SwarmMonitor`` -> ``Snapshot``.

``SwarmMonitor(bus, run, scenario)`` subscribes, on any ``Bus``, to

- ``keys.all_truth(run)``: every UAV's ``TruthState`` (decoded and sender-checked through a
  ``RejectCounter``; a rejected payload is counted and logged as an event, never raised);
- ``keys.radio_stats(run)``: the radio's counters (``radio_stats``);
- ``keys.events(run)``: ``RunEvent``s (the launcher's ``lost``/``dropped``, the radio's
  ``radio`` events: scheduled and live partitions, blackouts, heals, parameter changes), shown
  in the event log as they come;
- liveliness ``keys.all_alive(run)``, when the bus offers ``subscribe_alive`` (``ZenohBus``
  does, ``MemoryBus`` does not: there, health comes from message age alone).

Handlers only decode and store under one lock (they run on Zenoh's threads and must not
block, DESIGN §4); ``snapshot(now)`` builds the immutable ``Snapshot`` that
``swarmnet.dashboard.view.render`` draws. ``now`` is read from the same clock the monitor stamps
arrivals with (``clock``, ``time.monotonic`` by default; tests inject a fake one).

Health of a UAV process: ``swarmnet.dashboard.snapshot`` (``UavRow.health``). Radio stats
payloads: ``swarmnet.dashboard.radio_stats``. The names of both modules are re-exported here.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from types import ModuleType
from typing import Any, TypeVar

from swarmnet.core.liveness import GoalWatch
from swarmnet.dashboard import radio_stats
from swarmnet.dashboard import snapshot as shown
from swarmnet.dashboard.radio_stats import parse_radio_stats
from swarmnet.dashboard.snapshot import Event, Snapshot, UavRow
from swarmnet.errors import CodecError
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.base import Bus, Subscription
from swarmnet.transport.messages import RunEvent, TruthState
from swarmnet.transport.rejects import RejectCounter

M = TypeVar("M", TruthState, RunEvent)

END_WINDOW_S = 1.0
"""A token that goes while its UAV's newest truth is this close (simulated s) to the end of
the flight is not taken as a loss at once (``SwarmMonitor._finishing``)."""

_MOVED: dict[str, ModuleType] = {
    **{name: shown for name in shown.__all__},
    **{name: radio_stats for name in radio_stats.__all__},
}
"""What moved out of this module to ``snapshot`` and ``radio_stats``, and still imports from
here (``from swarmnet.dashboard.monitor import Snapshot`` as before the split)."""


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        return getattr(_MOVED[name], name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass
class _Uav:
    """Mutable per-UAV state, touched only under the monitor's lock."""

    truth: TruthState | None = None
    received_at: float | None = None
    token: bool | None = None
    """Liveliness: True present, False gone, None never heard of."""
    lost: bool = False
    done: bool = False
    """Its newest truth is of the scenario's last loop."""


class SwarmMonitor:
    """Collects truth, radio counters and liveliness of run ``run`` from ``bus``.

    Subscribes at construction; ``close()`` (or ``with``) releases the subscriptions but not
    the bus, which belongs to the caller. Thread-safe: handlers may run on any thread while
    another calls ``snapshot``.
    """

    def __init__(
        self,
        bus: Bus,
        run: str,
        scenario: Scenario | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        stale_after_s: float = 1.0,
        lost_after_s: float = 5.0,
        max_events: int = 200,
    ) -> None:
        if not 0.0 < stale_after_s <= lost_after_s:
            raise ValueError(
                f"need 0 < stale_after_s <= lost_after_s, got {stale_after_s}, {lost_after_s}"
            )
        self.run = keys.check_run(run)
        self.scenario = scenario
        self.stale_after_s = stale_after_s
        self.lost_after_s = lost_after_s
        self._clock = clock
        self._start = clock()
        self._lock = threading.Lock()
        self._uavs: dict[int, _Uav] = {}
        if scenario is not None:
            for uid in scenario.uav_ids:
                self._uavs[uid] = _Uav()
        self._radio: dict[str, float] = {}
        self._radio_shards: dict[int, dict[str, float]] = {}
        self._radio_at: float | None = None
        self.rejects = RejectCounter()
        self._events: deque[Event] = deque(maxlen=max_events)
        self._last_reject: Event | None = None
        self._last_reject_key: tuple[int | None, str] | None = None
        self._subs: list[Subscription] = []
        self.liveliness = False
        goal = scenario.goal if scenario is not None else None
        self._goal = None if goal is None else GoalWatch(goal.position, goal.tolerance_m)
        self._goal_t = -math.inf
        try:
            self._subs.append(bus.subscribe(keys.all_truth(run), self._on_truth))
            self._subs.append(bus.subscribe(keys.all_radio_stats(run), self._on_radio))
            self._subs.append(bus.subscribe(keys.events(run), self._on_event))
            # Duck-typed so any bus with liveliness works (ZenohBus; a test double).
            subscribe_alive = getattr(bus, "subscribe_alive", None)
            if subscribe_alive is not None:
                self._subs.append(
                    subscribe_alive(keys.all_alive(run), self._on_alive, self._on_gone)
                )
                self.liveliness = True
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------------ lifecycle

    def close(self) -> None:
        """Release the subscriptions (idempotent); the bus stays open."""
        subs, self._subs = self._subs, []
        for sub in subs:
            sub.close()

    def __enter__(self) -> SwarmMonitor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ handlers (store only)

    def _decode(self, now: float, key: str, payload: bytes, kind: type[M]) -> M | None:
        """Decode and check the sender; a reject is counted and logged, never raised."""
        try:
            msg = codec.decode(payload, kind)
            codec.check_sender(key, msg)
        except CodecError as e:
            self._reject(now, key, e)
            return None
        return msg

    def _on_truth(self, key: str, payload: bytes) -> None:
        now = self._clock()
        msg = self._decode(now, key, payload, TruthState)
        if msg is None:
            return
        with self._lock:
            uav = self._uavs.setdefault(msg.uav_id, _Uav())
            if uav.truth is None and uav.token is None:
                self._log(now, shown.JOINED, msg.uav_id, "first truth message")
            elif uav.lost:
                self._log(now, shown.BACK, msg.uav_id, "truth messages again")
            uav.lost = False
            uav.truth = msg
            uav.received_at = now
            if self.scenario is not None and msg.seq >= self.scenario.loops - 1 and not uav.done:
                uav.done = True
                self._log(now, shown.FINISHED, msg.uav_id, "flew the last loop")
            if self._goal is not None:
                self._watch_goal(msg)

    def _watch_goal(self, msg: TruthState) -> None:
        """Arrivals as they come; the swarm's progress once per new loop (lock held).

        The centroid is of the newest state of every UAV not lost: at a new loop's first
        message the others' are a loop older, a few centimetres against the metre of progress.
        """
        assert self._goal is not None
        self._goal.arrive(msg.uav_id, msg.stamp, msg.position)
        if msg.stamp > self._goal_t:
            self._goal_t = msg.stamp
            flying = [u.truth.position for u in self._uavs.values() if u.truth and not u.lost]
            self._goal.swarm(msg.stamp, flying)

    def _on_radio(self, key: str, payload: bytes) -> None:
        now = self._clock()
        counters = parse_radio_stats(payload)
        if counters is None:
            self._reject(now, key, validate.Rejected(validate.MALFORMED, "radio stats: not a map"))
            return
        shard = keys.radio_shard_of(key) or 0
        with self._lock:
            # A sharded radio (``radio/stats/<k>``): the counters are its shards' sums.
            self._radio_shards[shard] = counters
            total: dict[str, float] = {}
            for per_shard in self._radio_shards.values():
                for name, value in per_shard.items():
                    total[name] = total.get(name, 0.0) + value
            self._radio = total
            self._radio_at = now

    def _on_event(self, key: str, payload: bytes) -> None:
        now = self._clock()
        msg = self._decode(now, key, payload, RunEvent)
        if msg is None:
            return
        with self._lock:
            self._log(now, msg.kind, msg.subject, msg.detail)

    def _on_alive(self, key: str) -> None:
        self._on_token(key, present=True)

    def _on_gone(self, key: str) -> None:
        self._on_token(key, present=False)

    def _on_token(self, key: str, *, present: bool) -> None:
        uid = keys.parse_uav(key)
        if uid is None:
            return
        now = self._clock()
        with self._lock:
            uav = self._uavs.setdefault(uid, _Uav())
            if present:
                if uav.lost:
                    self._log(now, shown.BACK, uid, "liveliness token back")
                elif uav.token is None and uav.truth is None:
                    self._log(now, shown.JOINED, uid, "liveliness token")
                uav.lost = False
            elif not uav.lost and not uav.done and not self._finishing(uav):
                uav.lost = True
                self._log(now, shown.LEFT, uid, "liveliness token gone")
            uav.token = present

    def settled(self) -> bool:
        """Every UAV has flown its last loop or is lost: nothing more to show of this run.

        False while a token is gone but the last truth messages are still on their way, which
        is how every normal run ends (``DashboardLive`` waits for it before its last frame).
        Without a scenario the last loop is unknown: always settled.
        """
        if self.scenario is None:
            return True
        with self._lock:
            return all(u.done or u.lost for u in self._uavs.values())

    def _finishing(self, uav: _Uav) -> bool:
        """Its newest truth is of the flight's last ``END_WINDOW_S``: a token going now may be
        the end of the flight overtaking the last truth messages on their way (they travel
        apart), so the silence rule (``lost_after_s``) decides, not the token (lock held)."""
        s = self.scenario
        return (
            s is not None
            and uav.truth is not None
            and uav.truth.stamp >= s.duration_s - END_WINDOW_S
        )

    def _reject(self, now: float, key: str, error: CodecError) -> None:
        self.rejects.record(error, key)
        reason = error.reason if isinstance(error, validate.Rejected) else validate.MALFORMED
        uid = keys.parse_uav(key)
        with self._lock:
            # A flood of identical rejects must not push every other event out of the log:
            # a repeat of the newest event (same UAV, same reason) only bumps its count.
            last = self._events[-1] if self._events else None
            if (
                last is not None
                and last is self._last_reject
                and self._last_reject_key
                == (
                    uid,
                    reason,
                )
            ):
                self._events[-1] = self._last_reject = replace(
                    last, t=now - self._start, detail=f"{key}: {error}", count=last.count + 1
                )
                return
            self._log(now, shown.REJECTED, uid, f"{key}: {error}")
            self._last_reject = self._events[-1]
            self._last_reject_key = (uid, reason)

    def _log(self, now: float, kind: str, uav_id: int | None, detail: str) -> None:
        """Append an event (lock held)."""
        self._events.append(Event(now - self._start, kind, uav_id, detail))

    # ------------------------------------------------------------------ snapshot

    def snapshot(self, now: float | None = None) -> Snapshot:
        """The state at ``now`` (the monitor's clock; default: read it)."""
        if now is None:
            now = self._clock()
        with self._lock:
            rows = tuple(self._row(uid, uav, now) for uid, uav in sorted(self._uavs.items()))
            radio = tuple(self._radio.items())
            radio_age = None if self._radio_at is None else max(0.0, now - self._radio_at)
            events = tuple(self._events)
            watch = self._goal
            arrived = None if watch is None else len(watch.reached_at)
            all_at = None if watch is None else watch.all_reached_at
            stall = None if watch is None else watch.stall.current_s
            longest = None if watch is None else watch.stall.longest_s
        stamps = [row.stamp for row in rows if row.stamp is not None]
        s = self.scenario
        return Snapshot(
            run=self.run,
            elapsed_s=now - self._start,
            uavs=rows,
            scenario=s.name if s else None,
            mode=s.mode if s else None,
            sim_time_s=max(stamps) if stamps else None,
            obstacles=s.obstacles if s else (),
            goal=s.goal.position if s and s.goal else None,
            goal_tolerance_m=s.goal.tolerance_m if s and s.goal else None,
            uav_radius_m=s.uav_radius_m if s else None,
            radio=radio,
            radio_age_s=radio_age,
            rejected=tuple(sorted(self.rejects.snapshot().items())),
            events=events,
            liveliness=self.liveliness,
            arrived=arrived,
            all_arrived_at_s=all_at,
            stall_s=stall,
            longest_stall_s=longest,
        )

    def _row(self, uid: int, uav: _Uav, now: float) -> UavRow:
        """The row of one UAV (lock held); marks age-based losses as it finds them."""
        msg = uav.truth
        age = None if uav.received_at is None else max(0.0, now - uav.received_at)
        if (
            age is not None
            and age > self.lost_after_s
            and not uav.lost
            and not uav.done
            and uav.token is not True  # a token that is still there says "frozen", not "dead"
        ):
            uav.lost = True
            # Stamped when the silence crossed the limit, not when someone happened to look.
            assert uav.received_at is not None
            self._log(uav.received_at + self.lost_after_s, shown.LEFT, uid, "no truth message")
        health = self._health(uav, age)
        if msg is None:
            return UavRow(uid, health)
        vx, vy, vz = msg.velocity
        return UavRow(
            uav_id=uid,
            health=health,
            position=msg.position,
            speed_mps=math.sqrt(vx * vx + vy * vy + vz * vz),
            neighbours=msg.neighbours,
            nearest_neighbour_m=msg.nearest_neighbour_m,
            nearest_obstacle_m=msg.nearest_obstacle_m,
            neighbour_age_s=msg.neighbour_age_s,
            message_age_s=age,
            status=msg.health,
            stamp=msg.stamp,
        )

    def _health(self, uav: _Uav, age: float | None) -> str:
        if uav.done:
            return shown.DONE
        if uav.lost:
            return shown.LOST
        if age is None:
            return shown.WAITING
        return shown.STALE if age > self.stale_after_s else shown.ALIVE
