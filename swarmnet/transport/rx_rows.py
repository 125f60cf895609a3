"""The radio's batch rows on the wire (schema v2): fixed-width binary, checked in one go.

Every odometry entry of an ``RxBatch`` travels as one 72-byte little-endian record
(``ROW``: id int64, seq int64, stamp float64, position 3 x float64, velocity 3 x float64), the
batch's entries as one msgpack ``bin`` (``o``) and their delivery times, if any, as another
(``due``: float64 each). Schema v1 sent a msgpack array of nine numbers per entry: the radio
packed 63 of them per receiver per loop at 64 UAVs and every UAV unpacked and checked them
field by field, ~2 µs an entry of Python on both ends (issue 13). Here the radio builds a
frame's record once and joins records per receiver; a receiver unpacks a batch in one
``struct.iter_unpack`` call and checks it with a handful of numpy reductions over a view of
the bytes (no copy; a batch of fewer than ``VECTOR_FROM`` rows row by row). Float64 in and
out, so lockstep still reproduces ``swarm sim`` bit for bit.

The checks are the v1 checks, with the same reasons: an id outside 0..9999 is ``sender``, a
negative seq, a stamp outside 0..1e10, a position component beyond 1e5 m or a speed above
100 m/s is ``range``, NaN or infinity ``nonfinite``, a ``bin`` whose length is not a whole
number of records ``type``, more than ``MAX_BATCH`` entries ``oversize``. The vectorized
check only says "all plainly valid"; when it does not, the scalar checks of
``swarmnet.transport.validate`` run row by row and name the first bad value.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np

from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.types import Odometry
from swarmnet.transport.messages import MAX_UAV_ID
from swarmnet.transport.validate import (
    MAX_ABS_POSITION_M,
    MAX_BATCH,
    MAX_SPEED_MPS,
    MAX_STAMP_S,
    OVERSIZE,
    RANGE,
    TYPE,
    Rejected,
    check_odometry,
    check_position,
    check_seq,
    check_stamp,
    check_uav_id,
    check_velocity,
)

ROW: Final = struct.Struct("<qqd3d3d")
"""One entry: id, seq, stamp, px, py, pz, vx, vy, vz."""
ROW_BYTES: Final = ROW.size
MAX_ROWS_BYTES: Final = MAX_BATCH * ROW_BYTES
"""The longest ``bin`` a decoder accepts (a full batch)."""
_FIELDS: Final = 9
_SPEED2: Final = MAX_SPEED_MPS * MAX_SPEED_MPS


def odometry_record(o: Odometry) -> bytes:
    """The validated 72-byte record of ``o`` (``Rejected`` if a field is out of bounds)."""
    o = check_odometry(o)
    p, v = o.position, o.velocity
    return ROW.pack(o.uav_id, o.seq, o.stamp, p[0], p[1], p[2], v[0], v[1], v[2])


def pack_due(due: Sequence[float]) -> bytes:
    """Delivery times as consecutive float64 (already checked by the caller)."""
    return struct.pack(f"<{len(due)}d", *due)


def _entries(blob: object, name: str) -> int:
    if type(blob) is not bytes:
        raise Rejected(TYPE, f"{name}: expected binary rows, got {type(blob).__name__}")
    n, rest = divmod(len(blob), ROW_BYTES)
    if rest:
        raise Rejected(TYPE, f"{name}: {len(blob)} bytes is not a whole number of rows")
    if n > MAX_BATCH:
        raise Rejected(OVERSIZE, f"{name}: {n} entries > {MAX_BATCH}")
    return n


def _plainly_valid(blob: bytes, n: int) -> bool:
    """All rows within bounds (NaN fails every comparison, so it falls through too)."""
    ints = np.frombuffer(blob, "<i8").reshape(n, _FIELDS)
    floats = np.frombuffer(blob, "<f8").reshape(n, _FIELDS)
    ids, seqs = ints[:, 0], ints[:, 1]
    stamps, positions, velocities = floats[:, 2], floats[:, 3:6], floats[:, 6:9]
    lim = MAX_ABS_POSITION_M
    return bool(
        ids.min() >= 0
        and ids.max() <= MAX_UAV_ID
        and seqs.min() >= 0
        and stamps.min() >= 0.0
        and stamps.max() <= MAX_STAMP_S
        and positions.min() >= -lim
        and positions.max() <= lim
        and np.einsum("ij,ij->i", velocities, velocities).max() <= _SPEED2
    )


def _first_bad(blob: bytes, name: str) -> Rejected:
    """The scalar checks, row by row: the reason and field of the first bad value."""
    for i, r in enumerate(ROW.iter_unpack(blob)):
        try:
            check_uav_id(r[0], f"{name}[{i}].id")
            check_seq(r[1], f"{name}[{i}].seq")
            check_stamp(r[2], f"{name}[{i}].t")
            check_position(r[3:6], f"{name}[{i}].p")
            check_velocity(r[6:9], f"{name}[{i}].vel")
        except Rejected as e:
            return e
    return Rejected(RANGE, f"{name}: a row out of bounds")  # not reached: the checks agree


VECTOR_FROM: Final = 24
"""Batches of at least this many rows are checked with numpy reductions (~13 µs whatever the
size), smaller ones row by row in one boolean expression each (~0.5 µs a row): a 1-entry
batch decoded in 21 µs the numpy way against 6 µs in schema v1."""


def _row_ok(r: tuple[float, ...]) -> bool:
    """One unpacked row within bounds (ints and floats by construction of ``ROW``)."""
    lim = MAX_ABS_POSITION_M
    return (
        0 <= r[0] <= MAX_UAV_ID and r[1] >= 0 and 0.0 <= r[2] <= MAX_STAMP_S
        and -lim <= r[3] <= lim and -lim <= r[4] <= lim and -lim <= r[5] <= lim
        and r[6] * r[6] + r[7] * r[7] + r[8] * r[8] <= _SPEED2
    )  # fmt: skip


def decode_rows(blob: object, name: str = "o") -> tuple[Odometry, ...]:
    """The entries of ``blob``, in their order; ``Rejected`` naming the first bad one."""
    n = _entries(blob, name)
    assert type(blob) is bytes
    rows = list(ROW.iter_unpack(blob))
    valid = _plainly_valid(blob, n) if n >= VECTOR_FROM else all(map(_row_ok, rows))
    if not valid:
        raise _first_bad(blob, name)
    return tuple(Odometry(r[0], r[1], r[2], r[3:6], r[6:9]) for r in rows)


def decode_columns(blob: object, name: str = "o") -> OdometryRows:
    """``decode_rows`` as columns (views of ``blob``'s bytes, no ``Odometry`` per entry): the
    same checks, reasons and values."""
    n = _entries(blob, name)
    assert type(blob) is bytes
    if n >= VECTOR_FROM:
        valid = _plainly_valid(blob, n)
    else:
        valid = all(map(_row_ok, ROW.iter_unpack(blob)))
    if not valid:
        raise _first_bad(blob, name)
    ints = np.frombuffer(blob, "<i8").reshape(n, _FIELDS)
    floats = np.frombuffer(blob, "<f8").reshape(n, _FIELDS)
    return OdometryRows(ints[:, 0], ints[:, 1], floats[:, 2], floats[:, 3:6], floats[:, 6:9])


def due_column(blob: object, entries: int, name: str = "due") -> np.ndarray:
    """``unpack_due`` as one float64 array (a view of ``blob``)."""
    if type(blob) is not bytes:
        raise Rejected(TYPE, f"{name}: expected binary times, got {type(blob).__name__}")
    if len(blob) != 8 * entries:
        raise Rejected(RANGE, f"{name}: {len(blob)} bytes for {entries} entries")
    times = np.frombuffer(blob, "<f8")
    if entries and not (times.min() >= 0.0 and times.max() <= MAX_STAMP_S):
        for i, t in enumerate(times.tolist()):
            check_stamp(t, f"{name}[{i}]")
    return times


@dataclass(frozen=True, slots=True, eq=False)
class RxRows:
    """An ``RxBatch`` as a realtime UAV takes it in: its entries as columns."""

    receiver: int
    seq: int
    stamp: float
    rows: OdometryRows
    due: np.ndarray
    """(N,) delivery times, or (0,) for "on arrival" (``RxBatch.due`` empty)."""

    def batch(self) -> tuple[tuple[Odometry, ...], tuple[float, ...]]:
        """The entries and delivery times as ``RxBatch`` holds them (the slow path)."""
        return self.rows.odometry(), tuple(self.due.tolist())


def unpack_due(blob: object, entries: int, name: str = "due") -> tuple[float, ...]:
    """Checked delivery times, one per entry: float64, finite, within 0..1e10 s."""
    if type(blob) is not bytes:
        raise Rejected(TYPE, f"{name}: expected binary times, got {type(blob).__name__}")
    if len(blob) != 8 * entries:
        raise Rejected(RANGE, f"{name}: {len(blob)} bytes for {entries} entries")
    if not entries:
        return ()
    times = np.frombuffer(blob, "<f8")
    if not (times.min() >= 0.0 and times.max() <= MAX_STAMP_S):
        for i, t in enumerate(times.tolist()):
            check_stamp(t, f"{name}[{i}]")
    return struct.unpack(f"<{entries}d", blob)
