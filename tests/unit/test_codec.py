"""Codec: round trips, and hand-made malformed payloads rejected with the right reason."""

from __future__ import annotations

import math
from typing import Any

import msgpack
import pytest

from swarmnet.errors import CodecError
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.codec import Rejected, check_sender, decode, encode
from swarmnet.transport.messages import (
    CLOCK_ID,
    MAX_UAV_ID,
    RADIO_ID,
    ClockAck,
    ClockTick,
    Message,
    Odometry,
    RxBatch,
    TruthState,
    TxFrame,
)
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.rx_rows import MAX_ROWS_BYTES, ROW, VECTOR_FROM

ODOM = Odometry(3, 41, 12.5, (1.0, -2.0, 3.5), (0.5, 0.0, -0.25))

MESSAGES: list[Message] = [
    ODOM,
    TxFrame(ODOM, (1.1, -2.05, 3.4)),
    RxBatch(7, 9, 12.6, (ODOM, Odometry(4, 2, 12.4, (0.0, 0.0, 2.0), (0.0, 0.0, 0.0)))),
    RxBatch(7, 10, 12.7, ()),
    TruthState(3, 41, 12.5, (1.0, 2.0, 3.0), (0.0, 1.0, 0.0)),
    TruthState(3, 42, 12.6, (1.0, 2.0, 3.0), (0.0, 1.0, 0.0), 4, 2.75, 8.5, 0.12, "ok"),
    TruthState(
        3,
        43,
        12.7,
        (1.0, 2.0, 3.0),
        (0.0, 1.0, 0.0),
        neighbour_ids=(0, 1, 4),
        heard_ids=(1, 4),
    ),  # fmt: skip
    ClockTick(17, 1.7),
    ClockAck(3, 17, 1.7),
]


def raw(**changes: Any) -> bytes:
    """A valid odometry payload with header/body fields replaced (``None`` deletes a field)."""
    d: dict[str, Any] = msgpack.unpackb(encode(ODOM))
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return msgpack.packb(d)


def reason_of(payload: bytes, expected: type | None = None) -> str:
    with pytest.raises(CodecError) as info:
        decode(payload, expected)
    assert isinstance(info.value, Rejected)
    return info.value.reason


# ----------------------------------------------------------------------------- round trips


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: type(m).__name__)
def test_round_trip(msg: Message) -> None:
    payload = encode(msg)
    assert decode(payload) == msg
    assert decode(payload, type(msg)) == msg
    assert len(payload) < 200 or isinstance(msg, RxBatch)


def test_header_fields_are_a_versioned_map() -> None:
    d = msgpack.unpackb(encode(TxFrame(ODOM, (0.0, 0.0, 0.0))))
    assert d["v"] == codec.SCHEMA_VERSION
    assert (d["k"], d["src"], d["seq"], d["t"]) == ("tx", 3, 41, 12.5)


def test_ints_from_other_encoders_are_widened_to_float() -> None:
    msg = decode(raw(p=[1, 2, 3], vel=[0, 0, 1], t=5), Odometry)
    assert msg.position == (1.0, 2.0, 3.0) and all(type(x) is float for x in msg.position)
    assert type(msg.stamp) is float


def test_unknown_fields_are_ignored() -> None:
    assert decode(raw(extra="future field")) == ODOM


def test_full_batch_fits_the_payload_limit() -> None:
    big = RxBatch(1, 1, 1.0, (ODOM,) * validate.MAX_BATCH)
    assert decode(encode(big), RxBatch) == big


# ----------------------------------------------------------------------------- malformed


@pytest.mark.parametrize(
    "payload",
    [b"", b"\xc1", b"\xff" * 8, b"hello world", encode(ODOM)[:-3], encode(ODOM) + b"\x00"],
    ids=["empty", "reserved-byte", "ff", "text", "truncated", "trailing"],
)
def test_garbage_bytes(payload: bytes) -> None:
    assert reason_of(payload) == validate.MALFORMED


def test_not_a_map() -> None:
    assert reason_of(msgpack.packb([1, 2, 3])) == validate.MALFORMED
    assert reason_of(msgpack.packb({1: 2})) == validate.MALFORMED  # non-str map key


def test_not_bytes() -> None:
    assert reason_of("a string") == validate.TYPE  # type: ignore[arg-type]


@pytest.mark.parametrize("version", [1, 3, 0, "2", True, 2.0, None])
def test_wrong_version(version: object) -> None:
    assert reason_of(raw(v=version)) == validate.VERSION  # None: the field is missing


def test_unknown_and_unexpected_kind() -> None:
    assert reason_of(raw(k="teleport")) == validate.KIND
    assert reason_of(raw(k=7)) == validate.KIND
    assert reason_of(encode(ODOM), RxBatch) == validate.KIND


@pytest.mark.parametrize(
    "changes",
    [
        {"p": [math.nan, 0.0, 0.0]},
        {"p": [0.0, math.inf, 0.0]},
        {"vel": [0.0, 0.0, -math.inf]},
        {"vel": [math.nan, 0.0, 0.0]},
        {"t": math.nan},
    ],
)
def test_non_finite(changes: dict[str, Any]) -> None:
    assert reason_of(raw(**changes)) == validate.NONFINITE


def test_non_finite_in_batch_entry_and_true_position() -> None:
    d = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, (ODOM, ODOM))))
    d["o"] = _with_field(d["o"], 1, 4, math.nan)  # row 1, py
    assert reason_of(msgpack.packb(d)) == validate.NONFINITE
    d = msgpack.unpackb(encode(TxFrame(ODOM, (0.0, 0.0, 0.0))))
    d["tp"] = [0.0, 0.0, math.nan]
    assert reason_of(msgpack.packb(d)) == validate.NONFINITE


@pytest.mark.parametrize(
    "changes",
    [
        {"p": [1.0e5 + 1.0, 0.0, 0.0]},
        {"p": [0.0, 0.0, -2.0e5]},
        {"vel": [90.0, 90.0, 0.0]},  # each component fine, speed 127 m/s is not
        {"vel": [0.0, 0.0, 101.0]},
        {"seq": -1},
        {"seq": 2**64 - 1},
        {"t": -0.5},
        {"t": 1.0e11},
    ],
)
def test_out_of_range(changes: dict[str, Any]) -> None:
    assert reason_of(raw(**changes)) == validate.RANGE


@pytest.mark.parametrize("src", [-1, MAX_UAV_ID + 1, RADIO_ID, CLOCK_ID])
def test_uav_id_out_of_range(src: int) -> None:
    assert reason_of(raw(src=src)) == validate.SENDER


@pytest.mark.parametrize(
    "changes",
    [
        {"seq": 1.0},
        {"seq": True},
        {"src": "3"},
        {"src": False},
        {"p": "1,2,3"},
        {"p": [1.0, 2.0]},
        {"p": [1.0, 2.0, 3.0, 4.0]},
        {"p": [1.0, "2", 3.0]},
        {"vel": {"x": 1.0}},
        {"t": "now"},
        {"p": None},
        {"seq": None},
        {"src": None},
    ],
)
def test_wrong_types_and_missing_fields(changes: dict[str, Any]) -> None:
    assert reason_of(raw(**changes)) == validate.TYPE


def _with_field(rows: bytes, row: int, index: int, value: float | int) -> bytes:
    """``rows`` (binary, ``rx_rows.ROW``) with field ``index`` of entry ``row`` replaced."""
    fields = list(ROW.unpack_from(rows, row * ROW.size))
    fields[index] = value
    start = row * ROW.size
    return rows[:start] + ROW.pack(*fields) + rows[start + ROW.size :]


def test_wrong_types_in_batch() -> None:
    d = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, (ODOM,))))
    whole = d["o"]
    d["o"] = whole[:-8]  # not a whole number of rows
    assert reason_of(msgpack.packb(d)) == validate.TYPE
    d["o"] = "none"
    assert reason_of(msgpack.packb(d)) == validate.TYPE
    d["o"] = [list(ROW.unpack(whole))]  # schema v1's array of numbers
    assert reason_of(msgpack.packb(d)) == validate.TYPE
    d["o"], d["due"] = whole, [1.0]  # v1's array of times
    assert reason_of(msgpack.packb(d)) == validate.TYPE


@pytest.mark.parametrize(
    ("index", "value", "reason", "where"),
    [
        (0, -1, validate.SENDER, "o[2].id"),
        (0, MAX_UAV_ID + 1, validate.SENDER, "o[2].id"),
        (1, -5, validate.RANGE, "o[2].seq"),
        (2, -0.5, validate.RANGE, "o[2].t"),
        (2, 1.0e11, validate.RANGE, "o[2].t"),
        (2, math.inf, validate.NONFINITE, "o[2].t"),
        (3, 2.0e5, validate.RANGE, "o[2].p[0]"),
        (5, -math.inf, validate.NONFINITE, "o[2].p[2]"),
        (6, 101.0, validate.RANGE, "o[2].vel[0]"),
        (7, math.nan, validate.NONFINITE, "o[2].vel[1]"),
    ],
)
@pytest.mark.parametrize("entries", [4, 30])  # checked row by row, and with numpy
def test_bad_binary_row_names_its_entry(
    index: int, value: float, reason: str, where: str, entries: int
) -> None:
    assert (entries >= VECTOR_FROM) == (entries == 30)
    d = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, (ODOM,) * entries)))
    d["o"] = _with_field(_with_field(d["o"], 2, index, value), 3, index, value)
    with pytest.raises(Rejected) as info:
        decode(msgpack.packb(d), RxBatch)
    assert info.value.reason == reason
    assert info.value.detail.startswith(where)  # the first bad row, not the second


@pytest.mark.parametrize("entries", [1, 30])
def test_speed_over_the_limit_in_a_binary_row(entries: int) -> None:
    d = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, (ODOM,) * entries)))
    d["o"] = _with_field(_with_field(d["o"], 0, 6, 90.0), 0, 7, 90.0)  # 127 m/s
    assert reason_of(msgpack.packb(d), RxBatch) == validate.RANGE


def test_huge_arrays() -> None:
    row = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, (ODOM,))))["o"]
    d = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, ())))
    d["o"] = row * (validate.MAX_BATCH + 1)
    assert reason_of(msgpack.packb(d)) == validate.OVERSIZE
    # A 5-byte header claiming 4 billion entries must fail before anything is allocated.
    assert reason_of(b"\xdd\xff\xff\xff\xff") == validate.OVERSIZE
    assert reason_of(b"\xdf\xff\xff\xff\xff") == validate.OVERSIZE  # map32 of 4G pairs
    assert reason_of(raw(pad="x" * (validate.MAX_PAYLOAD_BYTES + 1))) == validate.OVERSIZE
    # A bin longer than a full batch's rows is refused before it is allocated.
    assert reason_of(raw(blob=b"\x00" * (MAX_ROWS_BYTES + 1))) == validate.OVERSIZE
    assert reason_of(raw(p=b"\x00" * 24)) == validate.TYPE  # a bin where numbers belong
    with pytest.raises(Rejected) as info:
        encode(RxBatch(3, 1, 1.0, (ODOM,) * (validate.MAX_BATCH + 1)))
    assert info.value.reason == validate.OVERSIZE


def test_truth_optional_fields_validated() -> None:
    base = msgpack.unpackb(encode(TruthState(3, 1, 1.0, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))))
    for field, value, reason in [
        ("nn", -1, validate.RANGE),
        ("nn", 2.0, validate.TYPE),
        ("dn", math.nan, validate.NONFINITE),
        ("do", -1.0, validate.RANGE),
        ("h", 5, validate.TYPE),
        ("h", "x" * 1000, validate.OVERSIZE),
        ("hi", [1, "a"], validate.TYPE),
    ]:
        assert reason_of(msgpack.packb({**base, field: value})) == reason, field
    assert decode(msgpack.packb({**base, "nn": None})) == decode(msgpack.packb(base))


def test_encode_validates_too() -> None:
    with pytest.raises(Rejected) as info:
        encode(Odometry(1, 1, 1.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0)))
    assert info.value.reason == validate.NONFINITE
    with pytest.raises(Rejected):
        encode(ClockAck(MAX_UAV_ID + 1, 1))
    with pytest.raises(Rejected):
        encode("not a message")  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- spoofing


def test_reserved_senders() -> None:
    d = msgpack.unpackb(encode(RxBatch(3, 1, 1.0, (ODOM,))))
    assert reason_of(msgpack.packb({**d, "src": 5})) == validate.SENDER  # a UAV posing as radio
    d = msgpack.unpackb(encode(ClockTick(1, 0.1)))
    assert reason_of(msgpack.packb({**d, "src": 3})) == validate.SENDER  # a UAV posing as clock


def test_check_sender() -> None:
    run = "r1"
    tx = TxFrame(ODOM, (0.0, 0.0, 0.0))  # from uav 3
    check_sender(keys.tx_odom(run, 3), tx)
    check_sender(keys.truth(run, 3), TruthState(3, 1, 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
    check_sender(keys.rx(run, 7), RxBatch(7, 1, 1.0, (ODOM,)))
    check_sender(keys.clock_ack(run, 3), ClockAck(3, 1))
    check_sender(keys.clock(run), ClockTick(1, 0.1))
    spoofed: list[tuple[str, Message]] = [
        (keys.tx_odom(run, 4), tx),  # uav 3 writing on uav 4's key
        (keys.rx(run, 3), RxBatch(7, 1, 1.0, ())),  # batch for 7 on 3's key
        (keys.clock_ack(run, 2), ClockAck(3, 1)),
        (keys.truth(run, 3), ClockTick(1, 0.1)),
        (keys.clock(run), ClockAck(3, 1)),
    ]
    for key, msg in spoofed:
        with pytest.raises(Rejected) as info:
            check_sender(key, msg)
        assert info.value.reason == validate.SENDER, key


# ----------------------------------------------------------------------------- counting


def test_reject_counter_counts_and_never_raises() -> None:
    rejects = RejectCounter()
    key = keys.tx_odom("r", 3)
    good = encode(TxFrame(ODOM, (0.0, 0.0, 0.0)))
    assert rejects.decode(key, good, TxFrame) == TxFrame(ODOM, (0.0, 0.0, 0.0))
    bad = [
        b"\x00garbage",
        raw(v=9),
        raw(p=[math.nan, 0.0, 0.0]),
        raw(p=[math.nan, 0.0, 0.0]),
        b"\xdd\xff\xff\xff\xff",
        good,  # spoofed: decoded fine, but on uav 4's key
    ]
    results = [rejects.decode(keys.tx_odom("r", 4) if p is good else key, p) for p in bad]
    assert results == [None] * len(bad)
    assert rejects.snapshot() == {
        validate.MALFORMED: 1,
        validate.VERSION: 1,
        validate.NONFINITE: 2,
        validate.OVERSIZE: 1,
        validate.SENDER: 1,
    }
    assert rejects.total == 6
    assert rejects.last is not None and "uav4" in rejects.last and "sender" in rejects.last


# ----------------------------------------------------------------------------- keys


def test_keys() -> None:
    assert keys.tx_odom("r1", 3) == "swarm/r1/uav3/tx/odom"
    assert keys.rx("r1", 0) == "swarm/r1/uav0/rx"
    assert keys.truth("r1", 12) == "swarm/r1/uav12/truth"
    assert keys.radio_stats("r1") == "swarm/r1/radio/stats"
    assert keys.radio_ctl("r1") == "swarm/r1/radio/ctl"
    assert keys.clock("r1") == "swarm/r1/clock"
    assert keys.alive("r1", 3) == "@swarm/r1/uav3/alive"
    for key, uav in [
        (keys.tx_odom("r", 5), 5),
        (keys.alive("r", 9), 9),
        (keys.clock_ack("r", 0), 0),
        (keys.clock("r"), None),
        (keys.radio_stats("r"), None),
        ("swarm/r/uav03/rx", None),  # not canonical
        ("swarm/r/uav99999/rx", None),
        ("other/r/uav1/rx", None),
        ("swarm", None),
    ]:
        assert keys.parse_uav(key) == uav, key
    assert keys.parse_run(keys.rx("run-7", 1)) == "run-7"
    for bad_run in ["", "a/b", "*", "**", "a b", "$x"]:
        with pytest.raises(ValueError):
            keys.rx(bad_run, 1)
    for bad_uav in [-1, MAX_UAV_ID + 1, True, 1.0]:
        with pytest.raises(ValueError):
            keys.rx("r", bad_uav)  # type: ignore[arg-type]


def test_rx_from_prebuilt_rows_is_byte_identical() -> None:
    from swarmnet.transport.codec import encode_rx_rows, odometry_row

    odoms = tuple(Odometry(i, 7 + i, 1.5, (1.0 * i, -2.0, 5.0), (0.5, 0.0, -0.1)) for i in range(3))
    expected = encode(RxBatch(receiver=4, seq=9, stamp=1.6, odometry=odoms))
    assert encode_rx_rows(4, 9, 1.6, [odometry_row(o) for o in odoms]) == expected
    bad = Odometry(1, 0, 1.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(CodecError):
        odometry_row(bad)
