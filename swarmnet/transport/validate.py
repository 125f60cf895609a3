"""Validation of wire values: the limits, the reject reasons, and one check per field type.

Both ends use these: ``codec.encode`` so a sender with a NaN finds out at once, ``codec.decode``
so a receiver rejects whatever does not fit (``Rejected`` with a short, stable ``reason``, which
``RejectCounter`` counts). Every check takes the field's name for its message.
"""

from __future__ import annotations

import math
from typing import Final

from swarmnet.core.types import Odometry, Vec3
from swarmnet.errors import CodecError
from swarmnet.transport.ids import MAX_UAV_ID, RADIO_ACTIONS, ControlValue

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
_FLOAT_ONLY: Final = {float}
_INT_ONLY: Final = {int}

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


def check_number(x: object, name: str, lo: float, hi: float) -> float:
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


def check_int(x: object, name: str, lo: int, hi: int) -> int:
    """``x`` as an int within ``[lo, hi]``."""
    if type(x) is not int:
        raise Rejected(TYPE, f"{name}: expected an int, got {type(x).__name__}")
    if not lo <= x <= hi:
        raise Rejected(RANGE, f"{name}: {x} outside [{lo}, {hi}]")
    return x


def check_uav_id(x: object, name: str) -> int:
    """``x`` as a UAV id (0 .. ``MAX_UAV_ID``)."""
    if type(x) is not int:
        raise Rejected(TYPE, f"{name}: expected an int, got {type(x).__name__}")
    if not 0 <= x <= MAX_UAV_ID:
        raise Rejected(SENDER, f"{name}: uav id {x} outside [0, {MAX_UAV_ID}]")
    return x


def check_vec3(v: object, name: str) -> tuple[object, object, object]:
    """The three elements of a 3-array ``v``."""
    if type(v) is not tuple and type(v) is not list:
        raise Rejected(TYPE, f"{name}: expected 3 numbers, got {type(v).__name__}")
    if len(v) != 3:
        raise Rejected(TYPE, f"{name}: expected 3 numbers, got {len(v)}")
    return v[0], v[1], v[2]


def check_position(v: object, name: str) -> Vec3:
    """``v`` as a position within ``MAX_ABS_POSITION_M``."""
    x, y, z = check_vec3(v, name)
    lim = MAX_ABS_POSITION_M
    return (check_number(x, f"{name}[0]", -lim, lim), check_number(y, f"{name}[1]", -lim, lim),
            check_number(z, f"{name}[2]", -lim, lim))  # fmt: skip


def check_velocity(v: object, name: str) -> Vec3:
    """``v`` as a velocity, each component and the speed within ``MAX_SPEED_MPS``."""
    x, y, z = check_vec3(v, name)
    lim = MAX_SPEED_MPS
    out = (check_number(x, f"{name}[0]", -lim, lim), check_number(y, f"{name}[1]", -lim, lim),
           check_number(z, f"{name}[2]", -lim, lim))  # fmt: skip
    if out[0] * out[0] + out[1] * out[1] + out[2] * out[2] > _SPEED2:
        raise Rejected(RANGE, f"{name}: speed above {MAX_SPEED_MPS:g} m/s")
    return out


def check_seq(x: object, name: str = "seq") -> int:
    """``x`` as a sequence number."""
    return check_int(x, name, 0, MAX_SEQ)


def check_stamp(x: object, name: str = "stamp") -> float:
    """``x`` as a stamp in seconds."""
    return check_number(x, name, 0.0, MAX_STAMP_S)


def check_opt_number(x: object, name: str, hi: float) -> float | None:
    """``None``, or ``x`` as a number within ``[0, hi]``."""
    return None if x is None else check_number(x, name, 0.0, hi)


def plainly_valid_odometry(uid: object, seq: object, t: object, p: object, v: object) -> bool:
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


def check_odometry(o: Odometry, name: str = "odometry") -> Odometry:
    """``o`` with every field validated (and ints widened to float)."""
    if plainly_valid_odometry(o.uav_id, o.seq, o.stamp, o.position, o.velocity):
        return o
    return Odometry(
        check_uav_id(o.uav_id, f"{name}.uav_id"),
        check_seq(o.seq, f"{name}.seq"),
        check_stamp(o.stamp, f"{name}.stamp"),
        check_position(o.position, f"{name}.position"),
        check_velocity(o.velocity, f"{name}.velocity"),
    )


def check_due_times(due: object, entries: int, name: str) -> list[float]:
    """Release times of a sent-ahead batch: one stamp per entry."""
    if type(due) is not tuple and type(due) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of times, got {type(due).__name__}")
    if len(due) != entries:
        raise Rejected(RANGE, f"{name}: {len(due)} times for {entries} entries")
    # Every batch of a realtime radio carries these: plainly valid ones skip the per-value
    # checks, in C calls only (all floats; a finite sum means no NaN or infinity, so min and
    # max are exact); anything else goes the slow way, which names the bad value.
    if not due:
        return []
    if (
        set(map(type, due)) == _FLOAT_ONLY
        and math.isfinite(sum(due))
        and min(due) >= 0.0
        and max(due) <= MAX_STAMP_S
    ):
        return list(due)
    return [check_stamp(t, f"{name}[{i}]") for i, t in enumerate(due)]


def check_id_list(ids: object, name: str) -> tuple[int, ...]:
    """A tuple of UAV ids (at most ``MAX_NEIGHBOURS``)."""
    if type(ids) is not tuple and type(ids) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of ids, got {type(ids).__name__}")
    if len(ids) > MAX_NEIGHBOURS:
        raise Rejected(OVERSIZE, f"{name}: {len(ids)} ids > {MAX_NEIGHBOURS}")
    # Every truth carries two of these (63 ids each at 64 UAVs): plainly valid lists are
    # checked in C calls; anything else goes id by id, which names the bad one.
    if not ids:
        return ()
    if set(map(type, ids)) == _INT_ONLY and min(ids) >= 0 and max(ids) <= MAX_UAV_ID:
        return tuple(ids)
    return tuple(check_uav_id(x, f"{name}[{i}]") for i, x in enumerate(ids))


def check_text(x: object, name: str, max_len: int) -> str:
    """``x`` as a str of at most ``max_len`` characters."""
    if type(x) is not str:
        raise Rejected(TYPE, f"{name}: expected a str, got {type(x).__name__}")
    if len(x) > max_len:
        raise Rejected(OVERSIZE, f"{name}: {len(x)} characters > {max_len}")
    return x


def check_flag(x: object, name: str) -> bool:
    """``x`` as a bool."""
    if type(x) is not bool:
        raise Rejected(TYPE, f"{name}: expected a bool, got {type(x).__name__}")
    return x


def check_counts(x: object, name: str, max_len: int) -> tuple[int, ...]:
    """``x`` as at most ``max_len`` counts."""
    if type(x) is not tuple and type(x) is not list:
        raise Rejected(TYPE, f"{name}: expected an array of counts, got {type(x).__name__}")
    if len(x) > max_len:
        raise Rejected(OVERSIZE, f"{name}: {len(x)} entries > {max_len}")
    return tuple(check_int(c, f"{name}[{i}]", 0, MAX_COUNT) for i, c in enumerate(x))


def check_named_counts(x: object, name: str) -> tuple[tuple[str, int], ...]:
    """A ``{name: count}`` map as sorted pairs (the map size is bounded by the unpacker)."""
    if type(x) is not dict:
        raise Rejected(TYPE, f"{name}: expected a map, got {type(x).__name__}")
    return tuple(
        sorted(
            (check_text(k, f"{name} key", MAX_NAME_LEN), check_int(v, f"{name}[{k}]", 0, MAX_COUNT))
            for k, v in x.items()
        )
    )


def check_health(h: object) -> str:
    """``h`` as a UAV's short status string."""
    if type(h) is not str:
        raise Rejected(TYPE, f"health: expected a str, got {type(h).__name__}")
    if len(h) > MAX_HEALTH_LEN:
        raise Rejected(OVERSIZE, f"health: {len(h)} characters > {MAX_HEALTH_LEN}")
    return h


def check_links(rows: object, name: str) -> tuple[tuple[int, int, tuple[int, ...]], ...]:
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
                check_uav_id(s, f"{name}[{i}].sender"),
                check_uav_id(r, f"{name}[{i}].receiver"),
                check_counts(counts, f"{name}[{i}].counts", MAX_LINK_COUNTS),
            )
        )
    return tuple(out)


def check_action(x: object) -> str:
    """``x`` as a radio control action (``RADIO_ACTIONS``)."""
    if type(x) is not str:
        raise Rejected(TYPE, f"action: expected a str, got {type(x).__name__}")
    if x not in RADIO_ACTIONS:
        raise Rejected(RANGE, f"action: {x!r} is not one of {', '.join(RADIO_ACTIONS)}")
    return x


def check_groups(x: object) -> tuple[tuple[int, ...], ...]:
    """``x`` as partition groups of UAV ids."""
    if type(x) is not tuple and type(x) is not list:
        raise Rejected(TYPE, f"groups: expected an array, got {type(x).__name__}")
    if len(x) > MAX_GROUPS:
        raise Rejected(OVERSIZE, f"groups: {len(x)} groups > {MAX_GROUPS}")
    return tuple(check_id_list(g, f"groups[{i}]") for i, g in enumerate(x))


def check_control_value(v: object, name: str) -> ControlValue:
    """A ``[radio]`` value: bool, int, float (not NaN; inf is a valid range), str, numbers."""
    if type(v) is bool or type(v) is int:
        return v
    if type(v) is float:
        if math.isnan(v):
            raise Rejected(NONFINITE, f"{name}: NaN")
        return v
    if type(v) is str:
        return check_text(v, name, MAX_NAME_LEN)
    if type(v) is tuple or type(v) is list:
        if len(v) > MAX_HISTOGRAM_BINS:
            raise Rejected(OVERSIZE, f"{name}: {len(v)} entries > {MAX_HISTOGRAM_BINS}")
        return tuple(
            check_number(x, f"{name}[{i}]", -MAX_STAMP_S, MAX_STAMP_S) for i, x in enumerate(v)
        )
    raise Rejected(TYPE, f"{name}: expected a number, bool, str or numbers, got {type(v).__name__}")
