"""What a binary record format (protobuf, as Foxglove reads it) would cost against today's JSON.

    flock /work/bench.lock .venv/bin/python benchmarks/bench_record_formats.py [--gathered 30]

A measurement for choosing record format 5, not a writer: the per-loop heavy messages of
``swarm sim`` at 9 UAVs (forest9_3d), 100 UAVs (forest9_3d grown) and a gathered 1000-UAV swarm
(``bench_record.py``'s worlds; their recorder calls captured), each encoded

- as today (format 4: ``swarmnet.record.loop_text``, ``graph_arrays``), and
- as protobuf wire bytes built with numpy: ``/swarm/states`` as rows of a fixed 94-byte
  ``Uav {fixed32 id; Vector3 position, velocity, odom_position}``, the neighbour lists as
  packed ``fixed32`` ids per UAV, the radio graph's mutual line as ``foxglove.LinePrimitive``
  points (``Point3`` rows) and packed ``fixed32`` indices, the poses as ``foxglove.Pose``
  rows (a ``PosesInFrame``, or one ``PoseInFrame`` per UAV up to 64 UAVs);

with the CPU time (best of ``--repeat``) of the encoding and of zstd level 1 on the loop's
bytes, and the compressed size. The protobuf bytes here are checked to decode (by a
schema-free wire reader) to the same numbers; nothing here is written to a file.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import zstandard

sys.path.insert(0, str(Path(__file__).parent))
from bench_record import Capture, scenario_of  # noqa: E402

from swarmnet.record.graph_arrays import ArrayRadioGraph  # noqa: E402
from swarmnet.record.link_keys import as_arrays  # noqa: E402
from swarmnet.record.loop_text import (  # noqa: E402
    headings,
    neighbours_json,
    points,
    poses_array_json,
    poses_json,
    states_json,
)
from swarmnet.record.numbers import int_text  # noqa: E402
from swarmnet.sim import simulate  # noqa: E402


def _double_rows(prefix: bytes, groups: list[tuple[bytes, int]]) -> tuple[bytes, list[int]]:
    """A fixed row template: ``prefix``, then per group its head bytes and that many tagged
    doubles (field numbers 1..n); returns the template and the byte offset of every double."""
    row, offsets = bytearray(prefix), []
    for head, n in groups:
        row += head
        for field in range(1, n + 1):
            row.append((field << 3) | 1)  # wire type 1: 64-bit
            offsets.append(len(row))
            row += bytes(8)
    return bytes(row), offsets


def _rows(template: bytes, offsets: list[int], n: int, columns: list[np.ndarray]) -> bytes:
    """``n`` copies of ``template`` with column k's doubles at ``offsets[k]``."""
    dtype = np.dtype(
        {
            "names": [f"f{k}" for k in range(len(offsets))],
            "formats": ["<f8"] * len(offsets),
            "offsets": offsets,
            "itemsize": len(template),
        }  # fmt: skip
    )
    buf = np.frombuffer(template * n, np.uint8).copy()
    rows = buf.view(dtype)
    for k, column in enumerate(columns):
        rows[f"f{k}"] = column
    return buf.tobytes()


def varint(v: int) -> bytes:
    out = bytearray()
    while v >= 0x80:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


def tag(field: int, wire: int) -> bytes:
    return varint((field << 3) | wire)


# Uav: fixed32 id = 1; Vector3 position = 2, velocity = 3, odom_position = 4 (each 27 bytes);
# in SwarmStates: repeated Uav uavs = 3.
_UAV, _UAV_OFF = _double_rows(b"", [(tag(2, 2) + varint(27), 3), (tag(3, 2) + varint(27), 3),
                                   (tag(4, 2) + varint(27), 3)])  # fmt: skip
_UAV_ROW = tag(3, 2) + varint(5 + len(_UAV)) + tag(1, 5) + bytes(4) + _UAV
_UAV_OFF = [o + len(_UAV_ROW) - len(_UAV) for o in _UAV_OFF]
_ID_AT = len(tag(3, 2) + varint(5 + len(_UAV))) + 1
# Point3 rows in LinePrimitive.points = 5.
_POINT, _POINT_OFF = _double_rows(tag(5, 2) + varint(27), [(b"", 3)])
# Pose rows: Vector3 position = 1, Quaternion orientation = 2 (x y z w); PosesInFrame.poses = 3.
_POSE_BODY = len(tag(1, 2)) + 1 + 27 + len(tag(2, 2)) + 1 + 36
_POSE_HEADS = [(tag(1, 2) + varint(27), 3), (tag(2, 2) + varint(36), 4)]
_POSE, _POSE_OFF = _double_rows(tag(3, 2) + varint(_POSE_BODY), _POSE_HEADS)


def states_proto(loop: int, t: float, ids: list[int], values: np.ndarray) -> bytes:
    n = len(ids)
    dtype = np.dtype({"names": ["id"], "formats": ["<u4"], "offsets": [_ID_AT],
                      "itemsize": len(_UAV_ROW)})  # fmt: skip
    dtype_f = np.dtype({"names": [f"f{k}" for k in range(9)], "formats": ["<f8"] * 9,
                        "offsets": _UAV_OFF, "itemsize": len(_UAV_ROW)})  # fmt: skip
    buf = np.frombuffer(_UAV_ROW * n, np.uint8).copy()
    buf.view(dtype)["id"] = ids
    rows = buf.view(dtype_f)
    for k in range(9):
        rows[f"f{k}"] = values[:, k]
    return tag(1, 0) + varint(loop) + tag(2, 1) + struct.pack("<d", t) + buf.tobytes()


def neighbours_proto(loop: int, t: float, table: Any, heard: Any) -> bytes:
    """Neighbour {fixed32 id = 1; repeated fixed32 ids = 2; uint32 count = 3;
    repeated fixed32 heard = 4; bool heard_all = 5} per owner, in Neighbours.neighbours = 3."""
    ids32 = table.ids.astype("<u4").tobytes()
    b = table.bounds.tolist()
    same = heard is table
    h32 = b"" if same or heard is None else heard.ids.astype("<u4").tobytes()
    hb = [] if same or heard is None else heard.bounds.tolist()
    parts = [tag(1, 0) + varint(loop) + tag(2, 1) + struct.pack("<d", t)]
    for k, owner in enumerate(table.owners.tolist()):
        size = b[k + 1] - b[k]
        body = tag(1, 5) + struct.pack("<I", owner)
        if size:
            body += tag(2, 2) + varint(4 * size) + ids32[4 * b[k] : 4 * b[k + 1]]
        body += tag(3, 0) + varint(size)
        if same:
            body += tag(5, 0) + b"\x01"
        elif hb:
            body += tag(4, 2) + varint(4 * (hb[k + 1] - hb[k])) + h32[4 * hb[k] : 4 * hb[k + 1]]
        parts.append(tag(3, 2) + varint(len(body)) + body)
    return b"".join(parts)


def line_proto(position: np.ndarray, picks: list[int], local: np.ndarray) -> bytes:
    """A LinePrimitive's points (Point3 rows) and packed fixed32 indices = 8."""
    p = position[picks]
    pts = _rows(_POINT, _POINT_OFF, len(picks), [p[:, 0], p[:, 1], p[:, 2]])
    idx = local.astype("<u4").tobytes()
    return pts + tag(8, 2) + varint(len(idx)) + idx


def poses_proto(values: np.ndarray) -> bytes:
    qz, qw = headings(values[:, 3:5])
    zero = np.zeros(len(values))
    cols = [values[:, 0], values[:, 1], values[:, 2], zero, zero, np.asarray(qz), np.asarray(qw)]
    return _rows(_POSE, _POSE_OFF, len(values), cols)


def wire_doubles(data: bytes) -> list[float]:
    """Every 64-bit field's value in ``data`` in order, nested messages opened (a schema-free
    check; a length-delimited field that does not parse as a message is skipped whole)."""
    out: list[float] = []

    def walk(b: bytes) -> None:
        i = 0
        while i < len(b):
            key, i = _read_varint(b, i)
            wire = key & 7
            if wire == 0:
                _, i = _read_varint(b, i)
            elif wire == 1:
                out.append(struct.unpack_from("<d", b, i)[0])
                i += 8
            elif wire == 5:
                i += 4
            elif wire == 2:
                n, i = _read_varint(b, i)
                saved = len(out)
                try:
                    walk(b[i : i + n])
                except (IndexError, struct.error, ValueError):
                    del out[saved:]  # packed numbers, not a message
                i += n
            else:
                raise ValueError(f"wire type {wire}")
            if i > len(b):
                raise ValueError("past the end")

    walk(data)
    return out


def _read_varint(b: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        c = b[i]
        i += 1
        result |= (c & 0x7F) << shift
        if c < 0x80:
            return result, i
        shift += 7


def best(run: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.process_time()
        run()
        times.append(time.process_time() - start)
    return min(times)


def measure(label: str, capture: Capture, repeat: int) -> None:
    loops = [args for name, args in capture.calls if name == "loop_arrays"]
    graph = ArrayRadioGraph()
    prepared = []
    for _, t, ids, values, table, heard in loops:
        ids = [int(u) for u in ids]
        table, heard = as_arrays(table, heard)
        pts = points(values[:, 0:3])
        known = np.asarray(ids, np.int64)
        graph.loop(0, known, pts, table, heard, lambda: {})
        mutual = next((line for line in graph._lines if line[0] == "mutual"), None)
        local = np.array([int(x) for x in mutual[2].split(",")] if mutual and mutual[2] else [],
                         np.int64)  # fmt: skip
        prepared.append((t, ids, values, table, heard, mutual[1] if mutual else [], local))
    n = len(prepared[0][1])

    def json_kinds(k: int) -> dict[str, Callable[[], list[bytes]]]:
        t, ids, values, table, heard, picks, local = prepared[k]
        pts = points(values[:, 0:3])  # made once a loop, shared by three messages

        def line() -> list[bytes]:  # as graph_arrays writes it: indices through int_text
            indices = int_text(local, starts=False)[0][:-1] if len(local) else b""
            return [",".join([pts[p] for p in picks]).encode() + indices]

        def poses() -> list[bytes]:
            if n <= 64:
                return poses_json(10**18, values, pts, True)
            return [poses_array_json(10**18, values, pts, True)]

        return {
            "points": lambda: [] if points(values[:, 0:3]) is None else [],
            "states": lambda: [states_json(k, t, ids, values, pts, True)],
            "neighbours": lambda: [neighbours_json(k, t, table, heard)],
            "radio line": line,
            "poses": poses,
        }

    def proto_kinds(k: int) -> dict[str, Callable[[], list[bytes]]]:
        t, ids, values, table, heard, picks, local = prepared[k]

        def poses() -> list[bytes]:
            blob = poses_proto(values)
            if n > 64:
                return [blob]
            size = len(blob) // n
            return [blob[i * size : (i + 1) * size] for i in range(n)]

        return {
            "points": lambda: [],
            "states": lambda: [states_proto(k, t, ids, values)],
            "neighbours": lambda: [neighbours_proto(k, t, table, heard)],
            "radio line": lambda: [line_proto(values[:, 0:3], picks, local)],
            "poses": poses,
        }

    # The protobuf states decode to the recorded numbers (ids aside).
    got = wire_doubles(states_proto(0, 0.5, prepared[0][1], prepared[0][2]))
    assert got == [0.5, *prepared[0][2].ravel().tolist()], "states do not decode"
    compressor = zstandard.ZstdCompressor(level=1)
    count = len(prepared)
    for name, kinds_of in (("JSON (format 4)", json_kinds), ("protobuf", proto_kinds)):
        per_loop = [kinds_of(k) for k in range(count)]
        cells = []
        for kind in per_loop[0]:
            cpu = best(lambda kind=kind, runs=per_loop: [loop[kind]() for loop in runs], repeat)
            cells.append(f"{cpu / count * 1e3:.3f}")
        blobs = [b"".join(b"".join(f()) for f in loop.values()) for loop in per_loop]
        zstd = best(lambda blobs=blobs: [compressor.compress(b) for b in blobs], repeat)
        size = sum(len(compressor.compress(b)) for b in blobs)
        raw = sum(map(len, blobs))
        print(f"| {label} | {name} | {' | '.join(cells)} | {zstd / count * 1e3:.3f} | "
              f"{raw / count / 1e3:.1f} | {size / count / 1e3:.1f} |", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--gathered", type=float, default=30.0)
    parser.add_argument("--sizes", type=int, nargs="+", default=[9, 100])
    args = parser.parse_args()
    when = time.strftime("%H:%M", time.gmtime())
    print(f"load average {os.getloadavg()[0]:.1f} (2 shared cores), {when} UTC\n")
    print(
        "CPU ms a loop (best of --repeat) of each message's encoding; the JSON points are "
        "formatted once a loop and shared by states, poses and the radio line\n"
    )
    print("| swarm | encoding | points | states | neighbours | radio line (mutual) | poses | "
          "zstd-1 of it all | raw kB a loop | zstd kB a loop |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n in args.sizes:
        sc = scenario_of(n)
        capture = Capture()
        simulate(sc, recorder=capture)  # type: ignore[arg-type]
        measure(f"{n} UAVs, {sc.meta()['name']}", capture, args.repeat)
    if args.gathered > 0:
        sc = replace(scenario_of(1000), duration_s=args.gathered + 1.0)
        capture = Capture(start_t=args.gathered)
        simulate(sc, recorder=capture)  # type: ignore[arg-type]
        measure(f"1000 UAVs gathered ({args.gathered:g} s)", capture, max(2, args.repeat // 2))


if __name__ == "__main__":
    main()
