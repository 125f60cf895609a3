"""Versioned msgpack codec for the wire messages, with validation on both ends.

Every payload is a msgpack map with a common header and a per-kind body::

    {"v": 2, "k": "odom", "src": 3, "seq": 42, "t": 12.5, ...body}

``v`` is ``SCHEMA_VERSION``, ``k`` the message kind, ``src`` the sender id, ``seq`` a
non-negative sequence number, ``t`` a stamp in seconds. Body keys per kind are listed in
``docs/formats.md``. Unknown keys are ignored (so an optional field can be added without a
version bump); missing or mistyped keys are rejected.

``decode`` never raises anything but ``CodecError`` (a ``Rejected`` carrying a short
``reason``), whatever bytes arrive: receivers catch it, count it in a ``RejectCounter`` and keep
flying (``swarmnet.transport.rejects``). ``encode`` applies the same validation
(``swarmnet.transport.validate``), so a sender with a NaN finds out at once rather than having
every receiver drop its messages.

Each kind's encoder and decoder stand side by side, so a field cannot change on one end only:
the flight-data kinds in ``swarmnet.transport.flight_kinds``, the control-plane kinds in
``swarmnet.transport.control_kinds``, the header they share in ``swarmnet.transport.wire``.
This module packs and unpacks, dispatches by kind and checks who may send what where.

Floats travel as float64 on purpose: lockstep runs must reproduce ``swarm sim`` bit for bit.
The radio's batch rows are fixed-width binary records (schema v2, ``swarmnet.transport.rx_rows``):
the one ``bin`` the decoder admits, and only as long as a full batch.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from typing import Any, Final, TypeVar, overload

import msgpack

from swarmnet.core.types import Odometry
from swarmnet.transport import control_kinds, flight_kinds
from swarmnet.transport.keys import parse_uav
from swarmnet.transport.messages import (
    RADIO_ID,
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
from swarmnet.transport.rx_rows import MAX_ROWS_BYTES, RxRows, odometry_record, pack_due
from swarmnet.transport.validate import (  # the reasons and ``Rejected`` are codec's too
    KIND,
    MALFORMED,
    MAX_BATCH,
    MAX_PAYLOAD_BYTES,
    OVERSIZE,
    SENDER,
    TYPE,
    VERSION,
    Rejected,
    check_due_times,
    check_seq,
    check_stamp,
    check_uav_id,
)
from swarmnet.transport.wire import SCHEMA_VERSION, Decoder, field, header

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


_ENCODERS: dict[type, Callable[[Any], dict[str, Any]]] = {
    **flight_kinds.ENCODERS,
    **control_kinds.ENCODERS,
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


def odometry_row(o: Odometry) -> bytes:
    """The validated wire record of ``o`` inside an ``RxBatch`` (``rx_rows.ROW``, 72 bytes).

    A relay puts one frame's odometry into every receiver's batch: building (and checking)
    its record once and passing it to ``encode_rx_rows`` saves that work N - 1 times a frame.
    """
    return odometry_record(o)


def encode_rx_rows(
    receiver: int,
    seq: int,
    stamp: float,
    rows: Sequence[bytes],
    due: Sequence[float] = (),
) -> bytes:
    """The same bytes as ``encode(RxBatch(receiver, seq, stamp, odometry, due))``, from the
    records ``odometry_row`` made of that odometry."""
    if len(rows) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"odometry: {len(rows)} entries > {MAX_BATCH}")
    d = header("rx", RADIO_ID, check_seq(seq), check_stamp(stamp))
    d["dst"] = check_uav_id(receiver, "receiver")
    d["o"] = b"".join(rows)
    if due:
        d["due"] = pack_due(check_due_times(due, len(rows), "due"))
    payload = _pack(d)
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise Rejected(OVERSIZE, f"payload {len(payload)} bytes > {MAX_PAYLOAD_BYTES}")
    return payload


# ----------------------------------------------------------------------------- decoding


# kind -> (message type, decoder, whether the header src must be a UAV id)
_DECODERS: dict[str, tuple[type, Decoder, bool]] = {
    **flight_kinds.DECODERS,
    **control_kinds.DECODERS,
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
            max_bin_len=MAX_ROWS_BYTES,  # the radio's batch rows, the only bin on the wire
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
    d, dec, src, seq, t = _envelope(payload, expected_kind)
    msg: Message = dec(d, src, seq, t)
    return msg


def decode_rx_rows(payload: bytes) -> RxRows:
    """``decode(payload, RxBatch)`` with the entries as columns (``rx_rows.RxRows``, no
    ``Odometry`` per entry): the same checks and rejections, in the same order."""
    d, _dec, src, seq, t = _envelope(payload, RxBatch)
    return flight_kinds.dec_rx_rows(d, src, seq, t)


def _envelope(
    payload: bytes, expected_kind: type[M] | None
) -> tuple[dict[str, Any], Callable[..., Any], int, int, float]:
    """The checked header of ``payload``: its fields, the kind's decoder, src, seq, stamp."""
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
    src = field(d, "src")
    if src_is_uav:
        src = check_uav_id(src, "src")
    elif type(src) is not int:  # radio/clock kinds: the decoder checks the exact reserved id
        raise Rejected(TYPE, f"src: expected an int, got {type(src).__name__}")
    return d, dec, src, check_seq(field(d, "seq")), check_stamp(field(d, "t"), "t")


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
    _check_owner(key, key_uav, kind_of(msg), owner_id(msg))


def check_receiver(key: str, rx: RxRows) -> None:
    """``check_sender`` for a batch decoded as columns: addressed to ``key``'s uav."""
    _check_owner(key, parse_uav(key), "rx", rx.receiver)


def _check_owner(key: str, key_uav: int | None, kind: str, owner: int) -> None:
    if key_uav is None:
        raise Rejected(SENDER, f"{kind} message on key {key!r} without a uav chunk")
    if owner != key_uav:
        raise Rejected(SENDER, f"id {owner} on key {key!r} of uav {key_uav}")
