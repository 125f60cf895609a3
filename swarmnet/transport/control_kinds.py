"""The run's control-plane kinds on the wire (tick, ack, stats, rstats, event, rctl): each
one's encoder next to its decoder, so a field cannot change on one end only
(``docs/formats.md`` lists the keys).

``swarmnet.transport.codec`` dispatches to them through ``ENCODERS`` and ``DECODERS``; the
decoders get the header's ``src``, ``seq`` and ``t`` already checked, and those of the
infrastructure kinds check that ``src`` is the one reserved id allowed to send them.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from swarmnet.transport.messages import (
    CLOCK_ID,
    CONTROL_ID,
    RADIO_ID,
    SUPERVISOR_ID,
    ClockAck,
    ClockTick,
    RadioControl,
    RadioStats,
    RunEvent,
    UavStats,
)
from swarmnet.transport.validate import (
    MAX_COUNT,
    MAX_DETAIL_LEN,
    MAX_HISTOGRAM_BINS,
    MAX_NAME_LEN,
    MAX_PID,
    SENDER,
    TYPE,
    Rejected,
    check_action,
    check_control_value,
    check_counts,
    check_flag,
    check_groups,
    check_id_list,
    check_int,
    check_links,
    check_named_counts,
    check_seq,
    check_stamp,
    check_text,
    check_uav_id,
)
from swarmnet.transport.wire import Decoder, field, header

# ----------------------------------------------------------------------------- encoding


def _enc_tick(m: ClockTick) -> dict[str, Any]:
    d = header("tick", CLOCK_ID, check_seq(m.tick, "tick"), check_stamp(m.t, "t"))
    if m.live is not None:
        d["live"] = check_id_list(m.live, "live")
    if m.epoch is not None:
        d["ep"] = check_stamp(m.epoch, "epoch")
    return d


def _enc_ack(m: ClockAck) -> dict[str, Any]:
    return header(
        "ack", check_uav_id(m.uav_id, "uav_id"), check_seq(m.tick, "tick"), check_stamp(m.t, "t")
    )


def _enc_uav_stats(m: UavStats) -> dict[str, Any]:
    d = header("stats", check_uav_id(m.uav_id, "uav_id"), check_seq(m.seq), check_stamp(m.stamp))
    d["pid"] = check_int(m.pid, "pid", 0, MAX_PID)
    d["n"] = check_int(m.loops, "loops", 0, MAX_COUNT)
    d["ovr"] = check_int(m.overruns, "overruns", 0, MAX_COUNT)
    d["hist"] = check_counts(m.age_hist, "age_hist", MAX_HISTOGRAM_BINS)
    d["rej"] = check_int(m.rejected, "rejected", 0, MAX_COUNT)
    d["fin"] = check_flag(m.final, "final")
    return d


def _enc_radio_stats(m: RadioStats) -> dict[str, Any]:
    d = header("rstats", RADIO_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["c"] = dict(check_named_counts(dict(m.counters), "counters"))
    d["r"] = dict(check_named_counts(dict(m.rejects), "rejects"))
    d["fin"] = check_flag(m.final, "final")
    if m.links:
        d["lk"] = [list(row) for row in check_links(m.links, "links")]
    return d


def _enc_control(m: RadioControl) -> dict[str, Any]:
    d = header("rctl", CONTROL_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["a"] = check_action(m.action)
    if m.groups:
        d["g"] = [list(g) for g in check_groups(m.groups)]
    if m.uav is not None:
        d["u"] = check_uav_id(m.uav, "uav")
    if m.changes:
        d["ch"] = {
            check_text(k, "changes key", MAX_NAME_LEN): check_control_value(v, f"changes[{k}]")
            for k, v in m.changes
        }
    return d


def _enc_event(m: RunEvent) -> dict[str, Any]:
    d = header("event", SUPERVISOR_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["kind"] = check_text(m.kind, "kind", MAX_NAME_LEN)
    d["subj"] = None if m.subject is None else check_uav_id(m.subject, "subject")
    d["d"] = check_text(m.detail, "detail", MAX_DETAIL_LEN)
    return d


# ----------------------------------------------------------------------------- decoding


def _dec_tick(d: dict[str, Any], src: int, seq: int, t: float) -> ClockTick:
    if src != CLOCK_ID:
        raise Rejected(SENDER, f"clock tick from {src}, only the clock ({CLOCK_ID}) may send it")
    live = d.get("live")
    epoch = d.get("ep")
    return ClockTick(
        seq,
        t,
        live=None if live is None else check_id_list(live, "live"),
        epoch=None if epoch is None else check_stamp(epoch, "ep"),
    )


def _dec_ack(d: dict[str, Any], src: int, seq: int, t: float) -> ClockAck:
    return ClockAck(src, seq, t)


def _dec_uav_stats(d: dict[str, Any], src: int, seq: int, t: float) -> UavStats:
    return UavStats(
        src,
        seq,
        t,
        pid=check_int(field(d, "pid"), "pid", 0, MAX_PID),
        loops=check_int(field(d, "n"), "n", 0, MAX_COUNT),
        overruns=check_int(field(d, "ovr"), "ovr", 0, MAX_COUNT),
        age_hist=check_counts(field(d, "hist"), "hist", MAX_HISTOGRAM_BINS),
        rejected=check_int(field(d, "rej"), "rej", 0, MAX_COUNT),
        final=check_flag(field(d, "fin"), "fin"),
    )


def _dec_radio_stats(d: dict[str, Any], src: int, seq: int, t: float) -> RadioStats:
    if src != RADIO_ID:
        raise Rejected(SENDER, f"radio stats from {src}, only the radio ({RADIO_ID}) may send it")
    return RadioStats(
        seq,
        t,
        counters=check_named_counts(field(d, "c"), "c"),
        rejects=check_named_counts(field(d, "r"), "r"),
        final=check_flag(field(d, "fin"), "fin"),
        links=check_links(d.get("lk", ()), "lk"),
    )


def _dec_control(d: dict[str, Any], src: int, seq: int, t: float) -> RadioControl:
    if src != CONTROL_ID:
        raise Rejected(SENDER, f"radio control from {src}, only a controller ({CONTROL_ID})")
    changes = d.get("ch")
    if changes is not None and type(changes) is not dict:
        raise Rejected(TYPE, f"ch: expected a map, got {type(changes).__name__}")
    uav = d.get("u")
    return RadioControl(
        seq,
        t,
        check_action(field(d, "a")),
        groups=check_groups(d.get("g", ())),
        uav=None if uav is None else check_uav_id(uav, "u"),
        changes=tuple(
            sorted(
                (check_text(k, "ch key", MAX_NAME_LEN), check_control_value(v, f"ch[{k}]"))
                for k, v in (changes or {}).items()
            )
        ),
    )


def _dec_event(d: dict[str, Any], src: int, seq: int, t: float) -> RunEvent:
    if src != SUPERVISOR_ID:
        raise Rejected(
            SENDER, f"run event from {src}, only the supervisor ({SUPERVISOR_ID}) may send it"
        )
    subject = d.get("subj")
    return RunEvent(
        seq,
        t,
        kind=check_text(field(d, "kind"), "kind", MAX_NAME_LEN),
        subject=None if subject is None else check_uav_id(subject, "subj"),
        detail=check_text(field(d, "d"), "d", MAX_DETAIL_LEN),
    )


ENCODERS: dict[type, Callable[[Any], dict[str, Any]]] = {
    ClockTick: _enc_tick,
    ClockAck: _enc_ack,
    UavStats: _enc_uav_stats,
    RadioStats: _enc_radio_stats,
    RunEvent: _enc_event,
    RadioControl: _enc_control,
}
# kind -> (message type, decoder, whether the header src must be a UAV id)
DECODERS: dict[str, tuple[type, Decoder, bool]] = {
    "tick": (ClockTick, _dec_tick, False),
    "ack": (ClockAck, _dec_ack, True),
    "stats": (UavStats, _dec_uav_stats, True),
    "rstats": (RadioStats, _dec_radio_stats, False),
    "event": (RunEvent, _dec_event, False),
    "rctl": (RadioControl, _dec_control, False),
}
