"""Codec fuzzing: whatever arrives, ``decode`` returns a message or raises ``CodecError``."""

from __future__ import annotations

from typing import Any

import msgpack
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.errors import CodecError
from swarmnet.transport import validate
from swarmnet.transport.codec import decode, encode
from swarmnet.transport.messages import (
    MAX_UAV_ID,
    ClockAck,
    ClockTick,
    Message,
    Odometry,
    RxBatch,
    TruthState,
    TxFrame,
)
from swarmnet.transport.rejects import RejectCounter

uav_ids = st.integers(0, MAX_UAV_ID)
seqs = st.integers(0, validate.MAX_SEQ)
stamps = st.floats(0.0, validate.MAX_STAMP_S, allow_nan=False)
coords = st.floats(-validate.MAX_ABS_POSITION_M, validate.MAX_ABS_POSITION_M, allow_nan=False)
positions = st.tuples(coords, coords, coords)
# Components up to 100/sqrt(3) keep every speed within the 100 m/s limit.
components = st.floats(-57.7, 57.7, allow_nan=False)
velocities = st.tuples(components, components, components)
odometries = st.builds(Odometry, uav_ids, seqs, stamps, positions, velocities)
distances = st.none() | st.floats(0.0, validate.MAX_DISTANCE_M, allow_nan=False)

messages: st.SearchStrategy[Message] = st.one_of(
    odometries,
    st.builds(TxFrame, odometries, positions),
    st.builds(RxBatch, uav_ids, seqs, stamps, st.lists(odometries, max_size=30).map(tuple)),
    st.builds(
        TruthState,
        uav_ids,
        seqs,
        stamps,
        positions,
        velocities,
        st.none() | st.integers(0, validate.MAX_NEIGHBOURS),
        distances,
        distances,
        distances,
        st.none() | st.text(max_size=validate.MAX_HEALTH_LEN),
    ),
    st.builds(ClockTick, seqs, stamps),
    st.builds(ClockAck, uav_ids, seqs, stamps),
)

# Any msgpack value: the shapes a hostile or buggy sender could produce.
msgpack_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**64 - 1)
    | st.floats()
    | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda children: (
        st.lists(children, max_size=8) | st.dictionaries(st.text(max_size=5), children, max_size=8)
    ),
    max_leaves=30,
)


def decodes_or_rejects(payload: bytes) -> Message | None:
    try:
        return decode(payload)
    except CodecError:
        return None


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=300))
def test_random_bytes_never_raise_anything_but_codec_error(payload: bytes) -> None:
    decodes_or_rejects(payload)


@settings(max_examples=300, deadline=None)
@given(msgpack_values)
def test_random_msgpack_never_raises_anything_but_codec_error(value: Any) -> None:
    decodes_or_rejects(msgpack.packb(value))


@settings(max_examples=300, deadline=None)
@given(messages)
def test_valid_messages_round_trip(msg: Message) -> None:
    assert decode(encode(msg)) == msg
    assert decode(encode(msg), type(msg)) == msg


@settings(max_examples=300, deadline=None)
@given(messages, st.data())
def test_mutated_messages_decode_or_reject(msg: Message, data: st.DataObject) -> None:
    """Replace one field of a valid payload by anything: the result is a clean reject or a
    message that is itself valid (it re-encodes and decodes to the same value)."""
    d: dict[str, Any] = msgpack.unpackb(encode(msg))
    field = data.draw(st.sampled_from(sorted(d)))
    d[field] = data.draw(msgpack_values)
    decoded = decodes_or_rejects(msgpack.packb(d))
    if decoded is not None:
        assert decode(encode(decoded)) == decoded


@settings(max_examples=200, deadline=None)
@given(messages, st.data())
def test_flipped_bytes_decode_or_reject(msg: Message, data: st.DataObject) -> None:
    payload = bytearray(encode(msg))
    index = data.draw(st.integers(0, len(payload) - 1))
    payload[index] = data.draw(st.integers(0, 255))
    decodes_or_rejects(bytes(payload))


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=40), max_size=20))
def test_reject_counter_counts_every_failure(payloads: list[bytes]) -> None:
    rejects = RejectCounter()
    results = [rejects.decode("swarm/r/uav1/tx/odom", p) for p in payloads]
    assert rejects.total == sum(r is None for r in results)
