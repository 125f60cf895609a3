"""``decode_rx_rows`` (a realtime UAV's batch as columns) decides as ``decode(…, RxBatch)``.

Whatever the payload, both accept it with the same header, entries and delivery times (bit for
bit), or both refuse it with the same reason and detail; and through ``RejectCounter`` the key
check (a batch addressed to another UAV) counts the same (issue 13).
"""

from __future__ import annotations

import math
import struct

import msgpack
import numpy as np
import pytest

from swarmnet.core.types import Odometry
from swarmnet.transport import keys, validate
from swarmnet.transport.codec import Rejected, decode, decode_rx_rows, encode
from swarmnet.transport.messages import RxBatch, TxFrame
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.rx_rows import ROW, VECTOR_FROM


def _odom(i: int) -> Odometry:
    return Odometry(i, 7 + i, 3.25 + i * 1e-3, (1.5 * i, -2.0, -0.0), (0.5, 1e-300, -0.25))


def _with_field(blob: bytes, row: int, index: int, value: float) -> bytes:
    fields = list(ROW.unpack_from(blob, row * ROW.size))
    fields[index] = value
    start = row * ROW.size
    return blob[:start] + ROW.pack(*fields) + blob[start + ROW.size :]


def _payloads() -> list[bytes]:
    out = []
    for n in (0, 1, 5, VECTOR_FROM, 63):
        entries = tuple(_odom(i) for i in range(n))
        out.append(encode(RxBatch(4, 9, 2.0, entries)))
        out.append(encode(RxBatch(4, 9, 2.0, entries, tuple(2.0 + 0.01 * i for i in range(n)))))
    base = msgpack.unpackb(encode(RxBatch(4, 9, 2.0, tuple(_odom(i) for i in range(30)))))
    for n in (4, 30):
        d = msgpack.unpackb(encode(RxBatch(4, 9, 2.0, tuple(_odom(i) for i in range(n)))))
        for index, value in [
            (0, -1), (0, 10_000), (1, -5), (2, -0.5), (2, 1e11), (2, math.inf),
            (3, 2e5), (5, -math.inf), (6, 101.0), (7, math.nan),
        ]:  # fmt: skip
            bad = dict(d)
            bad["o"] = _with_field(_with_field(d["o"], 2, index, value), 3, index, value)
            out.append(msgpack.packb(bad))
    for change in [
        {"o": base["o"][:-1]}, {"o": [1, 2]}, {"due": b"\x00" * 8}, {"due": [1.0]},
        {"due": struct.pack("<30d", *([1.0] * 29 + [-1.0]))}, {"src": 3}, {"dst": -1},
        {"k": "tx"}, {"v": 1}, {"seq": -1}, {"t": math.nan},
    ]:  # fmt: skip
        out.append(msgpack.packb({**base, **change}))
    out.append(encode(TxFrame(_odom(1), (0.0, 0.0, 0.0))))
    out.append(b"\xc1garbage")
    return out


@pytest.mark.parametrize("payload", _payloads())
def test_columns_decide_as_the_batch(payload: bytes) -> None:
    try:
        batch = decode(payload, RxBatch)
    except Rejected as e:
        with pytest.raises(Rejected) as info:
            decode_rx_rows(payload)
        assert (info.value.reason, info.value.detail) == (e.reason, e.detail)
        return
    rx = decode_rx_rows(payload)
    assert (rx.receiver, rx.seq, rx.stamp) == (batch.receiver, batch.seq, batch.stamp)
    odometry, due = rx.batch()
    assert odometry == batch.odometry and due == batch.due
    assert [math.copysign(1.0, o.position[2]) for o in odometry] == [
        math.copysign(1.0, o.position[2]) for o in batch.odometry
    ]  # -0.0 stays -0.0
    assert rx.rows.ids.dtype == np.int64 and rx.rows.position.shape == (len(batch.odometry), 3)


def test_a_batch_for_another_uav_is_counted_as_decode_counts_it() -> None:
    payload = encode(RxBatch(4, 1, 1.0, (_odom(1),)))
    columns, objects = RejectCounter(), RejectCounter()
    assert columns.decode_rx_rows(keys.rx("r", 5), payload) is None
    assert objects.decode(keys.rx("r", 5), payload, RxBatch) is None
    assert columns.snapshot() == objects.snapshot() == {validate.SENDER: 1}
    assert columns.last == objects.last
    rx = columns.decode_rx_rows(keys.rx("r", 4), payload)
    assert rx is not None and rx.rows.ids.tolist() == [1]
