"""The per-loop messages of a recording (states, neighbours, poses), formatted from arrays.

Each is the text ``json.dumps(..., separators=(",", ":"))`` writes for the message's dict
(``tests/unit/test_record_fast.py``): ``%r`` of a Python float is what json.dumps writes, and
arrays pass through ``tolist()`` (Python floats and ints) first. A position is formatted once a
loop and used in ``/swarm/states``, the pose and the radio graph: float formatting is most of
what the recording costs (~0.1-0.5 us a number). Non-finite values (a diverged simulation)
take the dict path, which writes them as null.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any, Final

import numpy as np

from swarmnet.record.graph_arrays import IdLists
from swarmnet.record.numbers import int_text
from swarmnet.record.schema import FRAME_ID

Lists = Mapping[int, Sequence[int]]
"""``{uav: ids}``: neighbour tables, or whom each UAV heard."""

POINT_FMT: Final = '{"x":%r,"y":%r,"z":%r}'
_UAV_FMT: Final = (
    '{"id":%d,"position":%s,"velocity":{"x":%r,"y":%r,"z":%r},'
    '"odom_position":{"x":%r,"y":%r,"z":%r}}'
)
_POSE_FMT: Final = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"' + FRAME_ID + '",'
    '"pose":{"position":%s,"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}}'
)


def finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, recursively (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def dumps(obj: Any) -> bytes:
    """Compact JSON of ``obj``, non-finite floats as null."""
    try:
        text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    except ValueError:
        # Rare path (a diverged state): the fast path above costs nothing when all is finite.
        text = json.dumps(finite_or_none(obj), separators=(",", ":"), allow_nan=False)
    return text.encode()


def vec(v: Sequence[float]) -> dict[str, float]:
    """``{x, y, z}`` of a vector."""
    return {"x": v[0], "y": v[1], "z": v[2]}


def points(position: np.ndarray) -> list[str]:
    """Every row of (N, 3) ``position`` as its JSON point (a non-finite one writes ``nan``:
    use only the finite ones)."""
    return [POINT_FMT % (x, y, z) for x, y, z in position.tolist()]


def states_json(
    loop: int, t: float, ids: Sequence[int], values: np.ndarray, point: Sequence[str]
) -> bytes:
    """``/swarm/states``: ``values`` (N, 9) is position, velocity, odometry position per row of
    ``ids``; ``point`` the rows' positions as JSON points."""
    if not np.isfinite(values).all():
        rows = values.tolist()
        return dumps(
            {
                "loop": loop,
                "t": t,
                "uavs": [
                    {
                        "id": int(u),
                        "position": vec(r[0:3]),
                        "velocity": vec(r[3:6]),
                        "odom_position": vec(r[6:9]),
                    }
                    for u, r in zip(ids, rows, strict=True)
                ],
            }
        )
    fmt = _UAV_FMT
    parts = [fmt % (u, p, *r) for u, p, r in zip(ids, point, values[:, 3:].tolist(), strict=True)]
    return f'{{"loop":{int(loop)},"t":{float(t)!r},"uavs":[{",".join(parts)}]}}'.encode()


_ENCODE: Final = json.JSONEncoder(separators=(",", ":")).encode
"""json.dumps's compact encoder (in C)."""


def int_lists(lists: IdLists) -> list[bytes]:
    """Each owner's ids as JSON list items (``1,2,3``): ``lists.ids`` non-negative."""
    text, starts = int_text(lists.ids)
    lo = starts[lists.bounds[:-1]]
    hi = np.maximum(starts[lists.bounds[1:]] - 1, lo)  # an empty list: empty, not [lo:-1]
    lo, hi = lo.tolist(), hi.tolist()
    return [text[a:b] for a, b in zip(lo, hi, strict=True)]


def _negative(lists: IdLists | None) -> bool:
    return lists is not None and len(lists.ids) > 0 and int(lists.ids.min()) < 0


def neighbours_json(
    loop: int, t: float, table: IdLists | Lists, heard: IdLists | Lists | None
) -> bytes:
    """``/swarm/neighbours``: every table owner's ids, count and (with ``heard``) whom it
    heard, by ascending id (``t`` is finite: the recorder checked it). ``{uav: ids}`` dicts
    (a small swarm) or ``IdLists``, not mixed."""
    if not isinstance(table, IdLists) or not (heard is None or isinstance(heard, IdLists)):
        assert not isinstance(table, IdLists) and not isinstance(heard, IdLists)
        return _neighbours_of_dicts(loop, t, table, heard)
    same = heard is None or np.array_equal(heard.owners, table.owners)
    if not same or _negative(table) or _negative(heard):
        return _neighbours_by_dicts(loop, t, table, heard)
    owners, counts = table.owners.tolist(), np.diff(table.bounds).tolist()
    ids = int_lists(table)
    if heard is None:
        fmt = b'{"id":%d,"ids":[%b],"count":%d}'
        entries = [fmt % e for e in zip(owners, ids, counts, strict=True)]
    else:
        fmt = b'{"id":%d,"ids":[%b],"count":%d,"heard":[%b]}'
        entries = [fmt % e for e in zip(owners, ids, counts, int_lists(heard), strict=True)]
    head = b'{"loop":%d,"t":%b,"neighbours":[' % (int(loop), json.dumps(t).encode())
    return head + b",".join(entries) + b"]}"


def _ints(values: Sequence[int]) -> str:
    return ",".join(map(str, map(int, values)))


def _neighbours_of_dicts(loop: int, t: float, table: Lists, heard: Lists | None) -> bytes:
    """``neighbours_json`` of a small swarm: f-strings, no arrays (their per-call cost is
    most of a 9-UAV loop's)."""
    parts = []
    for uav in sorted(table):
        ids = table[uav]
        entry = f'{{"id":{int(uav)},"ids":[{_ints(ids)}],"count":{len(ids)}'
        if heard is not None:
            entry += f',"heard":[{_ints(heard.get(uav, ()))}]'
        parts.append(entry + "}")
    return f'{{"loop":{int(loop)},"t":{json.dumps(t)},"neighbours":[{",".join(parts)}]}}'.encode()


def _neighbours_by_dicts(loop: int, t: float, table: IdLists, heard: IdLists | None) -> bytes:
    """``neighbours_json`` through json's encoder: owners of ``heard`` other than the
    table's, or negative ids."""
    lists = table.lists()
    heard_of = None if heard is None else heard.lists()
    entries = []
    for u, ids in lists.items():
        entry: dict[str, Any] = {"id": u, "ids": ids, "count": len(ids)}
        if heard_of is not None:
            entry["heard"] = heard_of.get(u, [])
        entries.append(entry)
    return _ENCODE({"loop": int(loop), "t": t, "neighbours": entries}).encode()


_EVENT_FMT: Final = '{"t":%s,"kind":%s,"uav_id":%s,"detail":%s}'
_STRING: Final = json.encoder.encode_basestring_ascii


def event_json(t: float, kind: str, uav_id: int | None, detail: str) -> bytes:
    """``/swarm/events``: ``{"t", "kind", "uav_id", "detail"}`` (``t`` finite: checked)."""
    plain = type(t) is float and type(kind) is str and type(detail) is str
    if plain and (uav_id is None or type(uav_id) is int):
        who = "null" if uav_id is None else str(uav_id)
        return (_EVENT_FMT % (repr(t), _STRING(kind), who, _STRING(detail))).encode()
    return dumps({"t": t, "kind": kind, "uav_id": uav_id, "detail": detail})


def heading_quaternion(vx: float, vy: float) -> tuple[float, float]:
    """(z, w) of the yaw-only orientation along the horizontal velocity, so Foxglove's pose
    arrow shows it; (0, 1) when standing still or not finite."""
    if not (math.isfinite(vx) and math.isfinite(vy)) or vx * vx + vy * vy < 1e-12:
        return 0.0, 1.0
    half = 0.5 * math.atan2(vy, vx)
    return math.sin(half), math.cos(half)


def poses_json(ns: int, values: np.ndarray, point: Sequence[str]) -> list[bytes]:
    """One ``foxglove.PoseInFrame`` per row: true position, heading along the velocity."""
    sec, nsec = divmod(ns, 1_000_000_000)
    out = []
    finite = np.isfinite(values[:, 0:3]).all(axis=1).tolist()
    for ok, p, (x, y, z, vx, vy) in zip(finite, point, values[:, 0:5].tolist(), strict=True):
        qz, qw = heading_quaternion(vx, vy)
        if ok:
            out.append((_POSE_FMT % (sec, nsec, p, qz, qw)).encode())
        else:
            orientation = {"x": 0.0, "y": 0.0, "z": qz, "w": qw}
            pose = {"position": vec((x, y, z)), "orientation": orientation}
            out.append(dumps({"timestamp": {"sec": sec, "nsec": nsec}, "frame_id": FRAME_ID,
                              "pose": pose}))  # fmt: skip
    return out
