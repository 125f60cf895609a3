"""What the launcher takes in: its subscriptions (on Zenoh's threads: decode and queue only)
and the handling of each message on its own thread (truth, stats, acks, tokens, fault
requests).

The truth messages, the bulk of it (every UAV's, every loop: 640 a second at 64 UAVs), wait
in Zenoh instead (a polled subscription, ``swarmnet.transport.zenoh_polled``) and the
launcher's loop takes them after each of its waits (``_take_truths``): through a handler each
one ran Python on zenoh-python's callback thread, took the GIL from the loop, queued and woke
it; at 64 realtime UAVs on 2 cores the callback threads were ~60 % of the launcher's samples
in a py-spy profile. Nothing reacts to a truth within a loop: a truth taken up to one wait
(50 ms) later changes no decision.
"""

from __future__ import annotations

from typing import Any

from swarmnet.runtime.fault_ctl import decode_request, fault_ctl_key, source_tag
from swarmnet.runtime.launch_state import LauncherState, Token, uav_of
from swarmnet.runtime.lost_link import DEAF
from swarmnet.runtime.proc import Stop
from swarmnet.transport import keys
from swarmnet.transport.messages import (
    ClockAck,
    ClockTick,
    RadioStats,
    RunEvent,
    TruthState,
    TxFrame,
    UavStats,
)
from swarmnet.transport.zenoh import ZenohBus

TRUTHS_KEPT_PER_LOOP = 2
"""Truths Zenoh keeps for the launcher between two takes: this many per UAV and loop of the
whole run, so none is ever dropped (a ring drops its oldest when full; the handler's inbox it
replaces had no bound either). A UAV sends one a loop, and again those an outage held back.
The ring grows as it fills: nothing is allocated for it up front (5 rings of 200,000 added
0.3 MB to a process)."""


def truth_capacity(uavs: int, loops: int) -> int:
    """Samples to keep for ``uavs`` UAVs flying ``loops`` loops."""
    return max(256, TRUTHS_KEPT_PER_LOOP * uavs * loops)


class _Sharded:
    """A radio shard's stats, tagged with the shard its key names."""

    __slots__ = ("shard", "stats")

    def __init__(self, shard: int, stats: RadioStats) -> None:
        self.shard, self.stats = shard, stats


class MessagesPart(LauncherState):
    """The launcher's intake: subscriptions and the handling of each message."""

    def _subscribe(self, bus: ZenohBus) -> None:
        run = self.run_id
        rj = self.rejects

        def put_decoded(kind: type[Any]) -> Any:
            def handler(key: str, payload: bytes) -> None:
                msg = rj.decode(key, payload, kind)
                if msg is not None:
                    self.inbox.put(msg)

            return handler

        def radio_stats(key: str, payload: bytes) -> None:
            shard = keys.radio_shard_of(key)
            msg = rj.decode(key, payload, RadioStats)
            if msg is not None and shard is not None:
                self.inbox.put(_Sharded(shard, msg))

        self._truths = bus.subscribe_polled(
            keys.all_truth(run),
            truth_capacity(len(self.scenario.uav_ids), self.scenario.loops),
        )
        bus.subscribe(keys.all_uav_stats(run), put_decoded(UavStats))
        bus.subscribe(keys.all_radio_stats(run), radio_stats)
        bus.subscribe(keys.clock(run), put_decoded(ClockTick))
        if self.options.clock == "lockstep":
            bus.subscribe(keys.all_clock_acks(run), put_decoded(ClockAck))
            # Frames too: they tell a UAV frozen before its broadcast from those waiting.
            bus.subscribe(keys.all_tx_odom(run), put_decoded(TxFrame))

        def token(up: bool) -> Any:
            def handler(key: str) -> None:
                name = keys.token_name(key)
                if name is not None:
                    self.inbox.put(Token(name, up))

            return handler

        bus.subscribe_alive(keys.all_alive(run), token(True), token(False))
        bus.subscribe_alive(keys.all_service_alive(run), token(True), token(False))
        bus.subscribe(fault_ctl_key(run), put_decoded(RunEvent))

    def _drain(self, wait_s: float) -> None:
        item = self.inbox.get(wait_s)
        while item is not None:
            if not isinstance(item, Stop):
                self._handle(item)
            item = self.inbox.get(0)
        self._take_truths()

    def _take_truths(self) -> None:
        """Handle every truth message Zenoh kept since the last take, in arrival order."""
        if self._truths is None:
            return
        for key, payload in self._truths.drain():
            truth = self.rejects.decode(key, payload, TruthState)
            if truth is not None:
                self._on_truth(truth)

    def _handle(self, item: object) -> None:
        if isinstance(item, UavStats):
            st = self.uavs.get(item.uav_id)
            if st is not None:
                st.stats = item
                if item.final:
                    st.final = item
        elif isinstance(item, _Sharded):
            self.radio.add(item.shard, item.stats)
        elif isinstance(item, ClockAck):
            authority = self._authority
            if authority is not None and self._bus is not None:
                step = authority.on_ack(item.uav_id, item.tick, self.clock.elapsed())
                self._publish_ticks(self._bus, step.publish)
        elif isinstance(item, TxFrame):
            if self._authority is not None:
                self._authority.on_frame(item.uav_id, item.stamp)
        elif isinstance(item, ClockTick):
            if item.epoch is not None and self.epoch is None:
                self.epoch = item.epoch
        elif isinstance(item, Token):
            self._on_token(item)
        elif isinstance(item, RunEvent):
            self._on_fault_request(item)

    def _on_truth(self, item: TruthState) -> None:
        prev = self.assembled.latest.get(item.uav_id)
        if (
            prev is not None
            and item.seq > prev.seq
            and (item.health == DEAF) != (prev.health == DEAF)
        ):
            if item.health == DEAF:
                how = self.scenario.lost_link
                detail = f"no radio batch for {how.timeout_s:g} s: deaf, {how.action}"
                self._event("deaf", item.uav_id, detail, item.stamp)
            else:
                self._event("resumed", item.uav_id, "hears the radio again", item.stamp)
        self.assembled.add(item)
        self.archive.add(item)

    def _on_fault_request(self, request: RunEvent) -> None:
        """A live ``swarm fault``: applied now, answered with a ``fault`` event."""
        tag = source_tag(request.seq)
        try:
            spec = decode_request(request)
        except ValueError as e:
            self._event("fault", None, f"refused ({tag}): {e}")
            return
        now = self._sim_now()
        if now is None or not self._flying:
            self._event("fault", None, f"refused ({tag}): the run is not flying")
            return
        uid = uav_of(spec.target)
        if uid is not None and uid not in self.uavs:
            self._event("fault", None, f"refused ({tag}): no UAV {uid} in this run")
            return
        self.injector.apply(spec, max(0.0, now), tag)

    def _on_token(self, token: Token) -> None:
        if token.up:
            self.tokens.add(token.name)
            for target in sorted(self._awaiting.pop(token.name, ())):
                self.injector.target_recovered(target)
                self._event("recovered", None, f"{target} is back")
        else:
            self.tokens.discard(token.name)
        uid = uav_of(token.name)
        if uid is None or uid not in self.uavs:
            return
        st = self.uavs[uid]
        if token.up:
            st.token, st.gone_at = True, None
        else:
            st.gone_at = self.clock.elapsed()
            authority = self._authority
            if authority is not None and st.final is None and self._bus is not None:
                step = authority.drop(uid, self.clock.elapsed())
                self._publish_ticks(self._bus, step.publish)
