"""Versioned msgpack codec for the wire messages, with validation on both ends.

Every payload is a msgpack map with a common header and a per-kind body::

    {"v": 1, "k": "odom", "src": 3, "seq": 42, "t": 12.5, ...body}

``v`` is ``SCHEMA_VERSION``, ``k`` the message kind, ``src`` the sender id, ``seq`` a
non-negative sequence number, ``t`` a stamp in seconds. Body keys per kind are listed in
``docs/formats.md``. Unknown keys are ignored (so an optional field can be added without a
version bump); missing or mistyped keys are rejected.

``decode`` never raises anything but ``CodecError`` (a ``Rejected`` carrying a short
``reason``), whatever bytes arrive: receivers catch it, count it in a ``RejectCounter`` and keep
flying. ``encode`` applies the same validation, so a sender with a NaN finds out at once rather
than having every receiver drop its messages.

Floats travel as float64 on purpose: lockstep runs must reproduce ``swarm sim`` bit for bit.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from typing import Any, Final, TypeVar, overload

import msgpack

from swarmnet.core.types import Odometry, Vec3
from swarmnet.errors import CodecError
from swarmnet.transport.keys import parse_uav
from swarmnet.transport.messages import (
    CLOCK_ID,
    CONTROL_ID,
    MAX_UAV_ID,
    RADIO_ACTIONS,
    RADIO_ID,
    SUPERVISOR_ID,
    ClockAck,
    ClockTick,
    ControlValue,
    Message,
    RadioControl,
    RadioStats,
    RunEvent,
    RxBatch,
    TruthState,
    TxFrame,
    UavStats,
)

SCHEMA_VERSION: Final = 1

MAX_PAYLOAD_BYTES: Final = 128 * 1024
"""Largest payload accepted; a full ``MAX_BATCH`` RxBatch is ~75 KiB."""
MAX_BATCH: Final = 1024
"""Most odometry entries in one RxBatch."""
MAX_ABS_POSITION_M: Final = 1.0e5
MAX_SPEED_MPS: Final = 100.0
MAX_DISTANCE_M: Final = 1.0e6
MAX_STAMP_S: Final = 1.0e10
MAX_SEQ: Final = 2**63 - 1
MAX_HEALTH_LEN: Final = 64
MAX_NEIGHBOURS: Final = MAX_BATCH
MAX_HISTOGRAM_BINS: Final = 256
MAX_COUNT: Final = 2**63 - 1
MAX_PID: Final = 2**31 - 1
MAX_NAME_LEN: Final = 64
MAX_DETAIL_LEN: Final = 1024
MAX_LINK_COUNTS: Final = 16
"""Most counts in one per-link row of ``RadioStats.links``."""
MAX_GROUPS: Final = 64

_SPEED2: Final = MAX_SPEED_MPS * MAX_SPEED_MPS

# Reject reasons: short, stable strings, used as RejectCounter keys and shown on the dashboard.
MALFORMED: Final = "malformed"  # not msgpack, or not a map, or trailing bytes
OVERSIZE: Final = "oversize"  # payload or array too large
VERSION: Final = "version"  # unknown schema version
KIND: Final = "kind"  # unknown or unexpected message kind
TYPE: Final = "type"  # a field is missing or has the wrong type
NONFINITE: Final = "nonfinite"  # NaN or infinity
RANGE: Final = "range"  # a finite value outside its limits
SENDER: Final = "sender"  # sender id out of range, or disagrees with the key (spoofing)

REASONS: Final = (MALFORMED, OVERSIZE, VERSION, KIND, TYPE, NONFINITE, RANGE, SENDER)


class Rejected(CodecError):
    """A payload failed decoding or validation; ``reason`` is one of ``REASONS``."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


M = TypeVar(
    "M", Odometry, TxFrame, RxBatch, TruthState, ClockTick, ClockAck, UavStats, RadioStats,
    RunEvent, RadioControl,
)  # fmt: skip


# ----------------------------------------------------------------------------- validation


def _num(x: object, name: str, lo: float, hi: float) -> float:
    """``x`` as a float within ``[lo, hi]``; ints are accepted (other encoders send them)."""
    # ``type(...) is`` rather than isinstance: bool is an int subclass and must not pass.
    if type(x) is float:
        if lo <= x <= hi:  # False for NaN too, so the fast path costs one comparison chain
            return x
        if not math.isfinite(x):
            raise Rejected(NONFINITE, f"{name}: not finite ({x})")
        raise Rejected(RANGE, f"{name}: {x} outside [{lo:g}, {hi:g}]")
    if type(x) is int:
        if lo <= x <= hi:
            return float(x)
        raise Rejected(RANGE, f"{name}: {x} outside [{lo:g}, {hi:g}]")
    raise Rejected(TYPE, f"{name}: expected a number, got {type(x).__name__}")


def _int(x: object, name: str, lo: int, hi: int) -> int:
    if type(x) is not int:
        raise Rejected(TYPE, f"{name}: expected an int, got {type(x).__name__}")
    if not lo <= x <= hi:
        raise Rejected(RANGE, f"{name}: {x} outside [{lo}, {hi}]")
    return x


def _uav_id(x: object, name: str) -> int:
    if type(x) is not int:
        raise Rejected(TYPE, f"{name}: expected an int, got {type(x).__name__}")
    if not 0 <= x <= MAX_UAV_ID:
        raise Rejected(SENDER, f"{name}: uav id {x} outside [0, {MAX_UAV_ID}]")
    return x


def _vec3(v: object, name: str) -> tuple[object, object, object]:
    if type(v) is not tuple and type(v) is not list:
        raise Rejected(TYPE, f"{name}: expected 3 numbers, got {type(v).__name__}")
    if len(v) != 3:
        raise Rejected(TYPE, f"{name}: expected 3 numbers, got {len(v)}")
    return v[0], v[1], v[2]


def _position(v: object, name: str) -> Vec3:
    x, y, z = _vec3(v, name)
    lim = MAX_ABS_POSITION_M
    return (_num(x, f"{name}[0]", -lim, lim), _num(y, f"{name}[1]", -lim, lim),
            _num(z, f"{name}[2]", -lim, lim))  # fmt: skip


def _velocity(v: object, name: str) -> Vec3:
    x, y, z = _vec3(v, name)
    lim = MAX_SPEED_MPS
    out = (_num(x, f"{name}[0]", -lim, lim), _num(y, f"{name}[1]", -lim, lim),
           _num(z, f"{name}[2]", -lim, lim))  # fmt: skip
    if out[0] * out[0] + out[1] * out[1] + out[2] * out[2] > _SPEED2:
        raise Rejected(RANGE, f"{name}: speed above {MAX_SPEED_MPS:g} m/s")
    return out


def _seq(x: object, name: str = "seq") -> int:
    return _int(x, name, 0, MAX_SEQ)


def _stamp(x: object, name: str = "stamp") -> float:
    return _num(x, name, 0.0, MAX_STAMP_S)


def _opt_num(x: object, name: str, hi: float) -> float | None:
    return None if x is None else _num(x, name, 0.0, hi)


def _fast_ok(uid: object, seq: object, t: object, p: object, v: object) -> bool:
    """True if the odometry fields are plainly valid: exact types, all in range.

    The hot path of every receiver (a 20-entry batch is 20 of these). One boolean expression,
    no allocation; anything it does not accept goes through the slow checks, which either
    accept (ints instead of floats, lists instead of tuples) or say exactly what is wrong. A
    NaN fails every comparison and an infinity fails the speed bound, so both fall through.
    """
    lim = MAX_ABS_POSITION_M
    return (
        type(uid) is int and 0 <= uid <= MAX_UAV_ID
        and type(seq) is int and 0 <= seq <= MAX_SEQ
        and type(t) is float and 0.0 <= t <= MAX_STAMP_S
        and type(p) is tuple and len(p) == 3
        and type(p[0]) is float and -lim <= p[0] <= lim
        and type(p[1]) is float and -lim <= p[1] <= lim
        and type(p[2]) is float and -lim <= p[2] <= lim
        and type(v) is tuple and len(v) == 3
        and type(v[0]) is float and type(v[1]) is float and type(v[2]) is float
        and v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= _SPEED2
    )  # fmt: skip


def _check_odometry(o: Odometry, name: str = "odometry") -> Odometry:
    """``o`` with every field validated (and ints widened to float)."""
    if _fast_ok(o.uav_id, o.seq, o.stamp, o.position, o.velocity):
        return o
    return Odometry(
        _uav_id(o.uav_id, f"{name}.uav_id"),
        _seq(o.seq, f"{name}.seq"),
        _stamp(o.stamp, f"{name}.stamp"),
        _position(o.position, f"{name}.position"),
        _velocity(o.velocity, f"{name}.velocity"),
    )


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
    o = _check_odometry(m)
    d = _header("odom", o.uav_id, o.seq, o.stamp)
    d["p"] = o.position
    d["vel"] = o.velocity
    return d


def _enc_tx(m: TxFrame) -> dict[str, Any]:
    o = _check_odometry(m.odometry)
    d = _header("tx", o.uav_id, o.seq, o.stamp)
    d["p"] = o.position
    d["vel"] = o.velocity
    d["tp"] = _position(m.true_position, "true_position")
    return d


def _enc_rx(m: RxBatch) -> dict[str, Any]:
    if len(m.odometry) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"odometry: {len(m.odometry)} entries > {MAX_BATCH}")
    d = _header("rx", RADIO_ID, _seq(m.seq), _stamp(m.stamp))
    d["dst"] = _uav_id(m.receiver, "receiver")
    d["o"] = [_odom_row(_check_odometry(o, f"odometry[{i}]")) for i, o in enumerate(m.odometry)]
    if m.due:
        d["due"] = _due_times(m.due, len(m.odometry), "due")
    return d


def _due_times(due: object, entries: int, name: str) -> list[float]:
    """Release times of a sent-ahead batch: one stamp per entry."""
    if type(due) is not tuple and type(due) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of times, got {type(due).__name__}")
    if len(due) != entries:
        raise Rejected(RANGE, f"{name}: {len(due)} times for {entries} entries")
    # Every batch of a realtime radio carries these: plainly valid ones skip the per-value
    # checks (a NaN fails the comparison and goes the slow way, which names it).
    if all(type(t) is float and 0.0 <= t <= MAX_STAMP_S for t in due):
        return list(due)
    return [_stamp(t, f"{name}[{i}]") for i, t in enumerate(due)]


def _enc_truth(m: TruthState) -> dict[str, Any]:
    d = _header("truth", _uav_id(m.uav_id, "uav_id"), _seq(m.seq), _stamp(m.stamp))
    d["p"] = _position(m.position, "position")
    d["vel"] = _velocity(m.velocity, "velocity")
    # Optional fields are omitted rather than sent as nil: smaller, and decode accepts both.
    if m.neighbours is not None:
        d["nn"] = _int(m.neighbours, "neighbours", 0, MAX_NEIGHBOURS)
    if m.nearest_neighbour_m is not None:
        d["dn"] = _num(m.nearest_neighbour_m, "nearest_neighbour_m", 0.0, MAX_DISTANCE_M)
    if m.nearest_obstacle_m is not None:
        d["do"] = _num(m.nearest_obstacle_m, "nearest_obstacle_m", 0.0, MAX_DISTANCE_M)
    if m.neighbour_age_s is not None:
        d["age"] = _num(m.neighbour_age_s, "neighbour_age_s", 0.0, MAX_STAMP_S)
    if m.health is not None:
        d["h"] = _health(m.health)
    if m.odom_position is not None:
        d["op"] = _position(m.odom_position, "odom_position")
    if m.neighbour_ids is not None:
        d["ni"] = _id_list(m.neighbour_ids, "neighbour_ids")
    return d


def _id_list(ids: object, name: str) -> tuple[int, ...]:
    """A tuple of UAV ids (at most ``MAX_NEIGHBOURS``)."""
    if type(ids) is not tuple and type(ids) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of ids, got {type(ids).__name__}")
    if len(ids) > MAX_NEIGHBOURS:
        raise Rejected(OVERSIZE, f"{name}: {len(ids)} ids > {MAX_NEIGHBOURS}")
    return tuple(_uav_id(x, f"{name}[{i}]") for i, x in enumerate(ids))


def _text(x: object, name: str, max_len: int) -> str:
    if type(x) is not str:
        raise Rejected(TYPE, f"{name}: expected a str, got {type(x).__name__}")
    if len(x) > max_len:
        raise Rejected(OVERSIZE, f"{name}: {len(x)} characters > {max_len}")
    return x


def _flag(x: object, name: str) -> bool:
    if type(x) is not bool:
        raise Rejected(TYPE, f"{name}: expected a bool, got {type(x).__name__}")
    return x


def _counts(x: object, name: str, max_len: int) -> tuple[int, ...]:
    if type(x) is not tuple and type(x) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of counts, got {type(x).__name__}")
    if len(x) > max_len:
        raise Rejected(OVERSIZE, f"{name}: {len(x)} entries > {max_len}")
    return tuple(_int(c, f"{name}[{i}]", 0, MAX_COUNT) for i, c in enumerate(x))


def _named_counts(x: object, name: str) -> tuple[tuple[str, int], ...]:
    """A ``{name: count}`` map as sorted pairs (the map size is bounded by the unpacker)."""
    if type(x) is not dict:
        raise Rejected(TYPE, f"{name}: expected a map, got {type(x).__name__}")
    return tuple(
        sorted(
            (_text(k, f"{name} key", MAX_NAME_LEN), _int(v, f"{name}[{k}]", 0, MAX_COUNT))
            for k, v in x.items()
        )
    )


def _health(h: object) -> str:
    if type(h) is not str:
        raise Rejected(TYPE, f"health: expected a str, got {type(h).__name__}")
    if len(h) > MAX_HEALTH_LEN:
        raise Rejected(OVERSIZE, f"health: {len(h)} characters > {MAX_HEALTH_LEN}")
    return h


def _enc_tick(m: ClockTick) -> dict[str, Any]:
    d = _header("tick", CLOCK_ID, _seq(m.tick, "tick"), _stamp(m.t, "t"))
    if m.live is not None:
        d["live"] = _id_list(m.live, "live")
    if m.epoch is not None:
        d["ep"] = _stamp(m.epoch, "epoch")
    return d


def _enc_ack(m: ClockAck) -> dict[str, Any]:
    return _header("ack", _uav_id(m.uav_id, "uav_id"), _seq(m.tick, "tick"), _stamp(m.t, "t"))


def _enc_uav_stats(m: UavStats) -> dict[str, Any]:
    d = _header("stats", _uav_id(m.uav_id, "uav_id"), _seq(m.seq), _stamp(m.stamp))
    d["pid"] = _int(m.pid, "pid", 0, MAX_PID)
    d["n"] = _int(m.loops, "loops", 0, MAX_COUNT)
    d["ovr"] = _int(m.overruns, "overruns", 0, MAX_COUNT)
    d["hist"] = _counts(m.age_hist, "age_hist", MAX_HISTOGRAM_BINS)
    d["rej"] = _int(m.rejected, "rejected", 0, MAX_COUNT)
    d["fin"] = _flag(m.final, "final")
    return d


def _enc_radio_stats(m: RadioStats) -> dict[str, Any]:
    d = _header("rstats", RADIO_ID, _seq(m.seq), _stamp(m.stamp))
    d["c"] = dict(_named_counts(dict(m.counters), "counters"))
    d["r"] = dict(_named_counts(dict(m.rejects), "rejects"))
    d["fin"] = _flag(m.final, "final")
    if m.links:
        d["lk"] = [list(row) for row in _links(m.links, "links")]
    return d


def _links(rows: object, name: str) -> tuple[tuple[int, int, tuple[int, ...]], ...]:
    """Per-link rows ``(sender, receiver, counts)``; on the wire each is a flat array."""
    if type(rows) is not tuple and type(rows) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of links, got {type(rows).__name__}")
    if len(rows) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"{name}: {len(rows)} links > {MAX_BATCH}")
    out = []
    for i, row in enumerate(rows):
        if type(row) is not tuple and type(row) is not list:
            raise Rejected(TYPE, f"{name}[{i}]: expected an array")
        if len(row) == 3 and type(row[2]) in (tuple, list):  # the message form
            s, r, counts = row[0], row[1], row[2]
        else:  # the wire form: [sender, receiver, count, ...]
            s, r, counts = (row[0], row[1], row[2:]) if len(row) >= 2 else (None, None, ())
        out.append(
            (
                _uav_id(s, f"{name}[{i}].sender"),
                _uav_id(r, f"{name}[{i}].receiver"),
                _counts(counts, f"{name}[{i}].counts", MAX_LINK_COUNTS),
            )
        )
    return tuple(out)


def _enc_control(m: RadioControl) -> dict[str, Any]:
    d = _header("rctl", CONTROL_ID, _seq(m.seq), _stamp(m.stamp))
    d["a"] = _action(m.action)
    if m.groups:
        d["g"] = [list(g) for g in _groups(m.groups)]
    if m.uav is not None:
        d["u"] = _uav_id(m.uav, "uav")
    if m.changes:
        d["ch"] = {
            _text(k, "changes key", MAX_NAME_LEN): _control_value(v, f"changes[{k}]")
            for k, v in m.changes
        }
    return d


def _action(x: object) -> str:
    if type(x) is not str:
        raise Rejected(TYPE, f"action: expected a str, got {type(x).__name__}")
    if x not in RADIO_ACTIONS:
        raise Rejected(RANGE, f"action: {x!r} is not one of {', '.join(RADIO_ACTIONS)}")
    return x


def _groups(x: object) -> tuple[tuple[int, ...], ...]:
    if type(x) is not tuple and type(x) is not list:
        raise Rejected(TYPE, f"groups: expected an array, got {type(x).__name__}")
    if len(x) > MAX_GROUPS:
        raise Rejected(OVERSIZE, f"groups: {len(x)} groups > {MAX_GROUPS}")
    return tuple(_id_list(g, f"groups[{i}]") for i, g in enumerate(x))


def _control_value(v: object, name: str) -> ControlValue:
    """A ``[radio]`` value: bool, int, float (not NaN; inf is a valid range), str, numbers."""
    if type(v) is bool or type(v) is int:
        return v
    if type(v) is float:
        if math.isnan(v):
            raise Rejected(NONFINITE, f"{name}: NaN")
        return v
    if type(v) is str:
        return _text(v, name, MAX_NAME_LEN)
    if type(v) is tuple or type(v) is list:
        if len(v) > MAX_HISTOGRAM_BINS:
            raise Rejected(OVERSIZE, f"{name}: {len(v)} entries > {MAX_HISTOGRAM_BINS}")
        return tuple(_num(x, f"{name}[{i}]", -MAX_STAMP_S, MAX_STAMP_S) for i, x in enumerate(v))
    raise Rejected(TYPE, f"{name}: expected a number, bool, str or numbers, got {type(v).__name__}")


def _enc_event(m: RunEvent) -> dict[str, Any]:
    d = _header("event", SUPERVISOR_ID, _seq(m.seq), _stamp(m.stamp))
    d["kind"] = _text(m.kind, "kind", MAX_NAME_LEN)
    d["subj"] = None if m.subject is None else _uav_id(m.subject, "subject")
    d["d"] = _text(m.detail, "detail", MAX_DETAIL_LEN)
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
    return _odom_row(_check_odometry(o))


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
    d = _header("rx", RADIO_ID, _seq(seq), _stamp(stamp))
    d["dst"] = _uav_id(receiver, "receiver")
    d["o"] = list(rows)
    if due:
        d["due"] = _due_times(list(due), len(rows), "due")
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
    if _fast_ok(src, seq, t, p, v):
        return Odometry(src, seq, t, p, v)  # type: ignore[arg-type]
    return Odometry(src, seq, t, _position(p, "p"), _velocity(v, "vel"))


def _dec_tx(d: dict[str, Any], src: int, seq: int, t: float) -> TxFrame:
    return TxFrame(_dec_odometry(d, src, seq, t), _position(_get(d, "tp"), "tp"))


def _dec_row(row: object, i: int) -> Odometry:
    if type(row) is not tuple or len(row) != 9:
        raise Rejected(TYPE, f"o[{i}]: expected an array of 9")
    p, v = row[3:6], row[6:9]
    if _fast_ok(row[0], row[1], row[2], p, v):
        return Odometry(row[0], row[1], row[2], p, v)
    return Odometry(
        _uav_id(row[0], f"o[{i}].id"),
        _seq(row[1], f"o[{i}].seq"),
        _stamp(row[2], f"o[{i}].t"),
        _position(row[3:6], f"o[{i}].p"),
        _velocity(row[6:9], f"o[{i}].vel"),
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
    due_times = () if due is None else tuple(_due_times(due, len(odometry), "due"))
    return RxBatch(_uav_id(_get(d, "dst"), "dst"), seq, t, odometry, due_times)


def _dec_truth(d: dict[str, Any], src: int, seq: int, t: float) -> TruthState:
    nn = d.get("nn")
    return TruthState(
        src,
        seq,
        t,
        _position(_get(d, "p"), "p"),
        _velocity(_get(d, "vel"), "vel"),
        neighbours=None if nn is None else _int(nn, "nn", 0, MAX_NEIGHBOURS),
        nearest_neighbour_m=_opt_num(d.get("dn"), "dn", MAX_DISTANCE_M),
        nearest_obstacle_m=_opt_num(d.get("do"), "do", MAX_DISTANCE_M),
        neighbour_age_s=_opt_num(d.get("age"), "age", MAX_STAMP_S),
        health=None if d.get("h") is None else _health(d["h"]),
        odom_position=None if d.get("op") is None else _position(d["op"], "op"),
        neighbour_ids=None if d.get("ni") is None else _id_list(d["ni"], "ni"),
    )


def _dec_tick(d: dict[str, Any], src: int, seq: int, t: float) -> ClockTick:
    if src != CLOCK_ID:
        raise Rejected(SENDER, f"clock tick from {src}, only the clock ({CLOCK_ID}) may send it")
    live = d.get("live")
    epoch = d.get("ep")
    return ClockTick(
        seq,
        t,
        live=None if live is None else _id_list(live, "live"),
        epoch=None if epoch is None else _stamp(epoch, "ep"),
    )


def _dec_ack(d: dict[str, Any], src: int, seq: int, t: float) -> ClockAck:
    return ClockAck(src, seq, t)


def _dec_uav_stats(d: dict[str, Any], src: int, seq: int, t: float) -> UavStats:
    return UavStats(
        src,
        seq,
        t,
        pid=_int(_get(d, "pid"), "pid", 0, MAX_PID),
        loops=_int(_get(d, "n"), "n", 0, MAX_COUNT),
        overruns=_int(_get(d, "ovr"), "ovr", 0, MAX_COUNT),
        age_hist=_counts(_get(d, "hist"), "hist", MAX_HISTOGRAM_BINS),
        rejected=_int(_get(d, "rej"), "rej", 0, MAX_COUNT),
        final=_flag(_get(d, "fin"), "fin"),
    )


def _dec_radio_stats(d: dict[str, Any], src: int, seq: int, t: float) -> RadioStats:
    if src != RADIO_ID:
        raise Rejected(SENDER, f"radio stats from {src}, only the radio ({RADIO_ID}) may send it")
    return RadioStats(
        seq,
        t,
        counters=_named_counts(_get(d, "c"), "c"),
        rejects=_named_counts(_get(d, "r"), "r"),
        final=_flag(_get(d, "fin"), "fin"),
        links=_links(d.get("lk", ()), "lk"),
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
        _action(_get(d, "a")),
        groups=_groups(d.get("g", ())),
        uav=None if uav is None else _uav_id(uav, "u"),
        changes=tuple(
            sorted(
                (_text(k, "ch key", MAX_NAME_LEN), _control_value(v, f"ch[{k}]"))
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
        kind=_text(_get(d, "kind"), "kind", MAX_NAME_LEN),
        subject=None if subject is None else _uav_id(subject, "subj"),
        detail=_text(_get(d, "d"), "d", MAX_DETAIL_LEN),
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
        src = _uav_id(src, "src")
    elif type(src) is not int:  # radio/clock kinds: the decoder checks the exact reserved id
        raise Rejected(TYPE, f"src: expected an int, got {type(src).__name__}")
    msg: Message = dec(d, src, _seq(_get(d, "seq")), _stamp(_get(d, "t"), "t"))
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


# ----------------------------------------------------------------------------- rejects


class RejectCounter:
    """Counts rejected payloads by reason; thread-safe (Zenoh callbacks run on its threads).

    Receivers decode through ``decode`` here so a bad message is counted and dropped, never
    raised into their loop::

        odom_batch = rejects.decode(key, payload, RxBatch)
        if odom_batch is None:
            return          # counted; rejects.last says why
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self.last: str | None = None
        """The latest rejection as ``"<key>: <reason>: <detail>"``, for the event log."""

    def record(self, error: CodecError, key: str = "") -> None:
        reason = error.reason if isinstance(error, Rejected) else MALFORMED
        with self._lock:
            self._counts[reason] = self._counts.get(reason, 0) + 1
            self.last = f"{key}: {error}" if key else str(error)

    @overload
    def decode(self, key: str, payload: bytes, expected_kind: type[M]) -> M | None: ...
    @overload
    def decode(self, key: str, payload: bytes, expected_kind: None = None) -> Message | None: ...
    def decode(
        self, key: str, payload: bytes, expected_kind: type[M] | None = None
    ) -> Message | None:
        """``decode`` plus ``check_sender``; ``None`` (and counted) if either rejects."""
        try:
            msg = decode(payload, expected_kind)
            check_sender(key, msg)
        except CodecError as e:
            self.record(e, key)
            return None
        return msg

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())

    def snapshot(self) -> dict[str, int]:
        """A copy of the counts by reason (reasons never seen are absent)."""
        with self._lock:
            return dict(self._counts)
