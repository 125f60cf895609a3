"""Versioned msgpack codec for the wire messages, with validation on both ends.

Every payload is a msgpack map with a common header and a per-kind body::

    {"v": 1, "k": "odom", "src": 3, "seq": 42, "t": 12.5, ...body}

``v`` is ``SCHEMA_VERSION``, ``k`` the message kind, ``src`` the sender id, ``seq`` a
non-negative sequence number, ``t`` a stamp in seconds. Body keys per kind are listed in
``docs/formats.md``. Unknown keys are ignored (so an optional field can be added without a
version bump); missing or mistyped keys are rejected.

``decode`` never raises anything but ``CodecError`` (a ``Rejected`` carrying a short
``reason``), whatever bytes arrive: receivers catch it, count it in a ``RejectCounter`` and keep
flying (``swarmnet.transport.rejects``). ``encode`` applies the same validation
(``swarmnet.transport.validate``), so a sender with a NaN finds out at once rather than having
every receiver drop its messages.

Why more than 400 lines: one encoder and one decoder per message kind (ten kinds), kept side by
side in one module so a field cannot change on one end only.

Floats travel as float64 on purpose: lockstep runs must reproduce ``swarm sim`` bit for bit.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, Final, TypeVar, overload

import msgpack

from swarmnet.core.types import Odometry
from swarmnet.transport.keys import parse_uav
from swarmnet.transport.messages import (
    CLOCK_ID,
    CONTROL_ID,
    RADIO_ID,
    SUPERVISOR_ID,
    ClockAck,
    ClockTick,
    Message,
    RadioControl,
    RadioStats,
    RunEvent,
    RxBatch,
    TruthState,
    TxFrame,
    UavStats,
)
from swarmnet.transport.validate import (  # the limits and reasons are codec's too
    KIND,
    MALFORMED,
    MAX_BATCH,
    MAX_COUNT,
    MAX_DETAIL_LEN,
    MAX_DISTANCE_M,
    MAX_HISTOGRAM_BINS,
    MAX_NAME_LEN,
    MAX_NEIGHBOURS,
    MAX_PAYLOAD_BYTES,
    MAX_PID,
    MAX_STAMP_S,
    OVERSIZE,
    SENDER,
    TYPE,
    VERSION,
    Rejected,
    check_action,
    check_control_value,
    check_counts,
    check_due_times,
    check_flag,
    check_groups,
    check_health,
    check_id_list,
    check_int,
    check_links,
    check_named_counts,
    check_number,
    check_odometry,
    check_opt_number,
    check_position,
    check_seq,
    check_stamp,
    check_text,
    check_uav_id,
    check_velocity,
    plainly_valid_odometry,
)

SCHEMA_VERSION: Final = 1


M = TypeVar(
    "M", Odometry, TxFrame, RxBatch, TruthState, ClockTick, ClockAck, UavStats, RadioStats,
    RunEvent, RadioControl,
)  # fmt: skip


# ----------------------------------------------------------------------------- encoding

_packer_local = threading.local()


def _pack(obj: dict[str, Any]) -> bytes:
    # A Packer per thread: reusing one is ~30% faster than msgpack.packb, but it is not
    # thread-safe and Zenoh callbacks may encode on the library's threads.
    packer = getattr(_packer_local, "packer", None)
    if packer is None:
        packer = msgpack.Packer(use_bin_type=True)
        _packer_local.packer = packer
    out: bytes = packer.pack(obj)
    return out


def _header(kind: str, src: int, seq: int, stamp: float) -> dict[str, Any]:
    return {"v": SCHEMA_VERSION, "k": kind, "src": src, "seq": seq, "t": stamp}


def _odom_row(o: Odometry) -> list[Any]:
    p, v = o.position, o.velocity
    return [o.uav_id, o.seq, o.stamp, p[0], p[1], p[2], v[0], v[1], v[2]]


def _enc_odometry(m: Odometry) -> dict[str, Any]:
    o = check_odometry(m)
    d = _header("odom", o.uav_id, o.seq, o.stamp)
    d["p"] = o.position
    d["vel"] = o.velocity
    return d


def _enc_tx(m: TxFrame) -> dict[str, Any]:
    o = check_odometry(m.odometry)
    d = _header("tx", o.uav_id, o.seq, o.stamp)
    d["p"] = o.position
    d["vel"] = o.velocity
    d["tp"] = check_position(m.true_position, "true_position")
    return d


def _enc_rx(m: RxBatch) -> dict[str, Any]:
    if len(m.odometry) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"odometry: {len(m.odometry)} entries > {MAX_BATCH}")
    d = _header("rx", RADIO_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["dst"] = check_uav_id(m.receiver, "receiver")
    d["o"] = [_odom_row(check_odometry(o, f"odometry[{i}]")) for i, o in enumerate(m.odometry)]
    if m.due:
        d["due"] = check_due_times(m.due, len(m.odometry), "due")
    return d


def _enc_truth(m: TruthState) -> dict[str, Any]:
    d = _header("truth", check_uav_id(m.uav_id, "uav_id"), check_seq(m.seq), check_stamp(m.stamp))
    d["p"] = check_position(m.position, "position")
    d["vel"] = check_velocity(m.velocity, "velocity")
    # Optional fields are omitted rather than sent as nil: smaller, and decode accepts both.
    if m.neighbours is not None:
        d["nn"] = check_int(m.neighbours, "neighbours", 0, MAX_NEIGHBOURS)
    if m.nearest_neighbour_m is not None:
        d["dn"] = check_number(m.nearest_neighbour_m, "nearest_neighbour_m", 0.0, MAX_DISTANCE_M)
    if m.nearest_obstacle_m is not None:
        d["do"] = check_number(m.nearest_obstacle_m, "nearest_obstacle_m", 0.0, MAX_DISTANCE_M)
    if m.neighbour_age_s is not None:
        d["age"] = check_number(m.neighbour_age_s, "neighbour_age_s", 0.0, MAX_STAMP_S)
    if m.health is not None:
        d["h"] = check_health(m.health)
    if m.odom_position is not None:
        d["op"] = check_position(m.odom_position, "odom_position")
    if m.neighbour_ids is not None:
        d["ni"] = check_id_list(m.neighbour_ids, "neighbour_ids")
    if m.heard_ids is not None:
        d["hi"] = check_id_list(m.heard_ids, "heard_ids")
    return d


def _enc_tick(m: ClockTick) -> dict[str, Any]:
    d = _header("tick", CLOCK_ID, check_seq(m.tick, "tick"), check_stamp(m.t, "t"))
    if m.live is not None:
        d["live"] = check_id_list(m.live, "live")
    if m.epoch is not None:
        d["ep"] = check_stamp(m.epoch, "epoch")
    return d


def _enc_ack(m: ClockAck) -> dict[str, Any]:
    return _header(
        "ack", check_uav_id(m.uav_id, "uav_id"), check_seq(m.tick, "tick"), check_stamp(m.t, "t")
    )


def _enc_uav_stats(m: UavStats) -> dict[str, Any]:
    d = _header("stats", check_uav_id(m.uav_id, "uav_id"), check_seq(m.seq), check_stamp(m.stamp))
    d["pid"] = check_int(m.pid, "pid", 0, MAX_PID)
    d["n"] = check_int(m.loops, "loops", 0, MAX_COUNT)
    d["ovr"] = check_int(m.overruns, "overruns", 0, MAX_COUNT)
    d["hist"] = check_counts(m.age_hist, "age_hist", MAX_HISTOGRAM_BINS)
    d["rej"] = check_int(m.rejected, "rejected", 0, MAX_COUNT)
    d["fin"] = check_flag(m.final, "final")
    return d


def _enc_radio_stats(m: RadioStats) -> dict[str, Any]:
    d = _header("rstats", RADIO_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["c"] = dict(check_named_counts(dict(m.counters), "counters"))
    d["r"] = dict(check_named_counts(dict(m.rejects), "rejects"))
    d["fin"] = check_flag(m.final, "final")
    if m.links:
        d["lk"] = [list(row) for row in check_links(m.links, "links")]
    return d


def _enc_control(m: RadioControl) -> dict[str, Any]:
    d = _header("rctl", CONTROL_ID, check_seq(m.seq), check_stamp(m.stamp))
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
    d = _header("event", SUPERVISOR_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["kind"] = check_text(m.kind, "kind", MAX_NAME_LEN)
    d["subj"] = None if m.subject is None else check_uav_id(m.subject, "subject")
    d["d"] = check_text(m.detail, "detail", MAX_DETAIL_LEN)
    return d


_ENCODERS: dict[type, Callable[[Any], dict[str, Any]]] = {
    Odometry: _enc_odometry,
    TxFrame: _enc_tx,
    RxBatch: _enc_rx,
    TruthState: _enc_truth,
    ClockTick: _enc_tick,
    ClockAck: _enc_ack,
    UavStats: _enc_uav_stats,
    RadioStats: _enc_radio_stats,
    RunEvent: _enc_event,
    RadioControl: _enc_control,
}


def encode(msg: Message) -> bytes:
    """``msg`` as a versioned msgpack payload; ``Rejected`` if it fails validation."""
    enc = _ENCODERS.get(type(msg))
    if enc is None:
        raise Rejected(KIND, f"cannot encode {type(msg).__name__}")
    payload = _pack(enc(msg))
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise Rejected(OVERSIZE, f"payload {len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
    return payload


def odometry_row(o: Odometry) -> list[Any]:
    """The validated wire row of ``o`` inside an ``RxBatch``.

    A relay puts one frame's odometry into every receiver's batch: building (and checking)
    its row once and passing it to ``encode_rx_rows`` saves that work N - 1 times a frame.
    """
    return _odom_row(check_odometry(o))


def encode_rx_rows(
    receiver: int,
    seq: int,
    stamp: float,
    rows: Sequence[list[Any]],
    due: Sequence[float] = (),
) -> bytes:
    """The same bytes as ``encode(RxBatch(receiver, seq, stamp, odometry, due))``, from the
    rows ``odometry_row`` made of that odometry."""
    if len(rows) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"odometry: {len(rows)} entries > {MAX_BATCH}")
    d = _header("rx", RADIO_ID, check_seq(seq), check_stamp(stamp))
    d["dst"] = check_uav_id(receiver, "receiver")
    d["o"] = list(rows)
    if due:
        d["due"] = check_due_times(list(due), len(rows), "due")
    payload = _pack(d)
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise Rejected(OVERSIZE, f"payload {len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
    return payload


# ----------------------------------------------------------------------------- decoding


def _get(d: dict[str, Any], key: str) -> object:
    try:
        return d[key]
    except KeyError:
        raise Rejected(TYPE, f"missing field {key!r}") from None


def _dec_odometry(d: dict[str, Any], src: int, seq: int, t: float) -> Odometry:
    p, v = _get(d, "p"), _get(d, "vel")
    if plainly_valid_odometry(src, seq, t, p, v):
        return Odometry(src, seq, t, p, v)  # type: ignore[arg-type]
    return Odometry(src, seq, t, check_position(p, "p"), check_velocity(v, "vel"))


def _dec_tx(d: dict[str, Any], src: int, seq: int, t: float) -> TxFrame:
    return TxFrame(_dec_odometry(d, src, seq, t), check_position(_get(d, "tp"), "tp"))


def _dec_row(row: object, i: int) -> Odometry:
    if type(row) is not tuple or len(row) != 9:
        raise Rejected(TYPE, f"o[{i}]: expected an array of 9")
    p, v = row[3:6], row[6:9]
    if plainly_valid_odometry(row[0], row[1], row[2], p, v):
        return Odometry(row[0], row[1], row[2], p, v)
    return Odometry(
        check_uav_id(row[0], f"o[{i}].id"),
        check_seq(row[1], f"o[{i}].seq"),
        check_stamp(row[2], f"o[{i}].t"),
        check_position(row[3:6], f"o[{i}].p"),
        check_velocity(row[6:9], f"o[{i}].vel"),
    )


def _dec_rx(d: dict[str, Any], src: int, seq: int, t: float) -> RxBatch:
    if src != RADIO_ID:
        raise Rejected(SENDER, f"rx batch from {src}, only the radio ({RADIO_ID}) may send it")
    rows = _get(d, "o")
    if type(rows) is not tuple:
        raise Rejected(TYPE, f"o: expected an array, got {type(rows).__name__}")
    if len(rows) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"o: {len(rows)} entries > {MAX_BATCH}")
    odometry = tuple(_dec_row(row, i) for i, row in enumerate(rows))
    due = d.get("due")
    due_times = () if due is None else tuple(check_due_times(due, len(odometry), "due"))
    return RxBatch(check_uav_id(_get(d, "dst"), "dst"), seq, t, odometry, due_times)


def _dec_truth(d: dict[str, Any], src: int, seq: int, t: float) -> TruthState:
    nn = d.get("nn")
    return TruthState(
        src,
        seq,
        t,
        check_position(_get(d, "p"), "p"),
        check_velocity(_get(d, "vel"), "vel"),
        neighbours=None if nn is None else check_int(nn, "nn", 0, MAX_NEIGHBOURS),
        nearest_neighbour_m=check_opt_number(d.get("dn"), "dn", MAX_DISTANCE_M),
        nearest_obstacle_m=check_opt_number(d.get("do"), "do", MAX_DISTANCE_M),
        neighbour_age_s=check_opt_number(d.get("age"), "age", MAX_STAMP_S),
        health=None if d.get("h") is None else check_health(d["h"]),
        odom_position=None if d.get("op") is None else check_position(d["op"], "op"),
        neighbour_ids=None if d.get("ni") is None else check_id_list(d["ni"], "ni"),
        heard_ids=None if d.get("hi") is None else check_id_list(d["hi"], "hi"),
    )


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
        pid=check_int(_get(d, "pid"), "pid", 0, MAX_PID),
        loops=check_int(_get(d, "n"), "n", 0, MAX_COUNT),
        overruns=check_int(_get(d, "ovr"), "ovr", 0, MAX_COUNT),
        age_hist=check_counts(_get(d, "hist"), "hist", MAX_HISTOGRAM_BINS),
        rejected=check_int(_get(d, "rej"), "rej", 0, MAX_COUNT),
        final=check_flag(_get(d, "fin"), "fin"),
    )


def _dec_radio_stats(d: dict[str, Any], src: int, seq: int, t: float) -> RadioStats:
    if src != RADIO_ID:
        raise Rejected(SENDER, f"radio stats from {src}, only the radio ({RADIO_ID}) may send it")
    return RadioStats(
        seq,
        t,
        counters=check_named_counts(_get(d, "c"), "c"),
        rejects=check_named_counts(_get(d, "r"), "r"),
        final=check_flag(_get(d, "fin"), "fin"),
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
        check_action(_get(d, "a")),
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
        kind=check_text(_get(d, "kind"), "kind", MAX_NAME_LEN),
        subject=None if subject is None else check_uav_id(subject, "subj"),
        detail=check_text(_get(d, "d"), "d", MAX_DETAIL_LEN),
    )


_Decoder = Callable[[dict[str, Any], int, int, float], Any]

# kind -> (message type, decoder, whether the header src must be a UAV id)
_DECODERS: dict[str, tuple[type, _Decoder, bool]] = {
    "odom": (Odometry, _dec_odometry, True),
    "tx": (TxFrame, _dec_tx, True),
    "rx": (RxBatch, _dec_rx, False),
    "truth": (TruthState, _dec_truth, True),
    "tick": (ClockTick, _dec_tick, False),
    "ack": (ClockAck, _dec_ack, True),
    "stats": (UavStats, _dec_uav_stats, True),
    "rstats": (RadioStats, _dec_radio_stats, False),
    "event": (RunEvent, _dec_event, False),
    "rctl": (RadioControl, _dec_control, False),
}
KINDS: Final = tuple(_DECODERS)
_KIND_OF: dict[type, str] = {cls: kind for kind, (cls, _, _) in _DECODERS.items()}


def _unpack(payload: bytes) -> dict[str, Any]:
    if type(payload) is not bytes:
        raise Rejected(TYPE, f"payload: expected bytes, got {type(payload).__name__}")
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise Rejected(OVERSIZE, f"payload {len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
    try:
        # The max_* limits bound what the unpacker allocates before we look at anything, so a
        # 5-byte header claiming a 4-billion-entry array fails fast instead of eating memory.
        # use_list=False: arrays come back as tuples, which are already our Vec3 type.
        obj = msgpack.unpackb(
            payload,
            raw=False,
            use_list=False,
            strict_map_key=True,
            max_str_len=4096,
            max_bin_len=0,
            max_ext_len=0,
            max_array_len=MAX_BATCH,
            max_map_len=64,
        )
    except ValueError as e:
        # msgpack signals over-limit lengths with ValueError("... exceeds max_..._len").
        reason = OVERSIZE if "exceeds max" in str(e) else MALFORMED
        raise Rejected(reason, f"msgpack: {e}") from None
    except Exception as e:  # any other unpacker failure is, to us, garbage bytes
        raise Rejected(MALFORMED, f"msgpack: {type(e).__name__}: {e}") from None
    if type(obj) is not dict:
        raise Rejected(MALFORMED, f"top level: expected a map, got {type(obj).__name__}")
    return obj


@overload
def decode(payload: bytes, expected_kind: type[M]) -> M: ...
@overload
def decode(payload: bytes, expected_kind: None = None) -> Message: ...
def decode(payload: bytes, expected_kind: type[M] | None = None) -> Message:
    """The message in ``payload``; ``Rejected`` (a ``CodecError``) if anything is wrong.

    ``expected_kind`` (a message class) rejects any other kind with reason ``kind``.
    """
    d = _unpack(payload)
    version = d.get("v")
    if version != SCHEMA_VERSION or type(version) is not int:
        raise Rejected(VERSION, f"schema version {version!r}, this codec reads {SCHEMA_VERSION}")
    kind = d.get("k")
    entry = _DECODERS.get(kind) if type(kind) is str else None
    if entry is None:
        raise Rejected(KIND, f"unknown message kind {kind!r}")
    cls, dec, src_is_uav = entry
    if expected_kind is not None and cls is not expected_kind:
        raise Rejected(KIND, f"expected {_KIND_OF.get(expected_kind)!r}, got {kind!r}")
    src = _get(d, "src")
    if src_is_uav:
        src = check_uav_id(src, "src")
    elif type(src) is not int:  # radio/clock kinds: the decoder checks the exact reserved id
        raise Rejected(TYPE, f"src: expected an int, got {type(src).__name__}")
    msg: Message = dec(d, src, check_seq(_get(d, "seq")), check_stamp(_get(d, "t"), "t"))
    return msg


def kind_of(msg: Message) -> str:
    """The wire kind string of ``msg`` (``"odom"``, ``"tx"``, ...)."""
    return _KIND_OF[type(msg)]


def owner_id(msg: Message) -> int:
    """The id a key's uav chunk must carry for ``msg``: the receiver for a RxBatch, else the
    sender."""
    return msg.receiver if isinstance(msg, RxBatch) else msg.uav_id


def check_sender(key: str, msg: Message) -> None:
    """Reject (reason ``sender``) a message whose id disagrees with ``key``'s uav chunk.

    On ``swarm/<run>/uav<k>/...`` a TxFrame, Odometry, TruthState or ClockAck must come from
    UAV ``k`` and a RxBatch must be addressed to ``k``; a ClockTick belongs on the clock key,
    not on a UAV key. Without ACLs (DESIGN §4) this stops a UAV from speaking for another one
    by writing on its key, as long as it cannot also forge the header — and with per-UAV ACLs
    the key itself is authenticated, which makes this check the whole story.
    """
    key_uav = parse_uav(key)
    if isinstance(msg, ClockTick | RadioStats | RunEvent | RadioControl):
        # Infrastructure messages: they belong on run-wide keys, never on a UAV's own key.
        if key_uav is not None:
            raise Rejected(SENDER, f"{kind_of(msg)} message on uav key {key!r}")
        return
    if key_uav is None:
        raise Rejected(SENDER, f"{kind_of(msg)} message on key {key!r} without a uav chunk")
    if owner_id(msg) != key_uav:
        raise Rejected(SENDER, f"id {owner_id(msg)} on key {key!r} of uav {key_uav}")
