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
from functools import lru_cache
from itertools import chain
from typing import Any, Final

import numpy as np

from swarmnet.record.float_text import reprs
from swarmnet.record.link_keys import IdLists
from swarmnet.record.numbers import int_text
from swarmnet.record.schema import FRAME_ID

Lists = Mapping[int, Sequence[int]]
"""``{uav: ids}``: neighbour tables, or whom each UAV heard."""

POINT_FMT: Final = '{"x":%s,"y":%s,"z":%s}'
"""A JSON point of three float texts (``float_text.reprs``: what ``%r`` writes, cheaper)."""
_UAV_FMT: Final = (
    '{"id":%d,"position":%s,"velocity":{"x":%s,"y":%s,"z":%s},'
    '"odom_position":{"x":%s,"y":%s,"z":%s}}'
)
_POSE_HEAD: Final = '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"' + FRAME_ID + '","pose":'
_POSE: Final = '{"position":%s,"orientation":{"x":0.0,"y":0.0,"z":%s,"w":%s}}'
"""A pose of its point's text and its heading's two float texts."""
_POSE_BODY: Final = _POSE + "}"
_POSE_FMT: Final = _POSE_HEAD + _POSE_BODY
SEP: Final = "\n"
"""Separates the texts of a batch formatted at once: compact JSON never holds a raw newline
(json's encoders write it as ``\\n``)."""


@lru_cache(maxsize=256)
def repeated(fmt: str, n: int, sep: str) -> str:
    """``fmt`` n times joined by ``sep``: one ``%`` formats a whole batch (one call into C
    instead of n), the swarm sizes of a run cached."""
    return sep.join([fmt] * n)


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
    if not len(position):
        return []
    return (repeated(POINT_FMT, len(position), SEP) % tuple(reprs(position))).split(SEP)


def states_json(
    loop: int,
    t: float,
    ids: Sequence[int],
    values: np.ndarray,
    point: Sequence[str],
    finite: bool | None = None,
    rest: Sequence[Sequence[str]] | None = None,
) -> bytes:
    """``/swarm/states``: ``values`` (N, 9) is position, velocity, odometry position per row of
    ``ids``; ``point`` the rows' positions as JSON points; ``finite``: whether every value is
    finite (None: look); ``rest``: the texts of columns 3-8 when already written
    (``loop_floats``)."""
    if finite is None:
        finite = bool(np.isfinite(values).all())
    if not finite:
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
    head = f'{{"loop":{int(loop)},"t":{float(t)!r},"uavs":['
    if not len(ids):
        return (head + "]}").encode()
    # One format of the whole message: id, point and the six other numbers of each row.
    if rest is None:
        texts = reprs(values[:, 3:9])
        rest = [texts[c::6] for c in range(6)]
    rows = chain.from_iterable(zip(ids, point, *rest, strict=True))
    return (head + repeated(_UAV_FMT, len(ids), ",") % tuple(rows) + "]}").encode()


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
        heard_ids = ids if heard is table else int_lists(heard)
        entries = [fmt % e for e in zip(owners, ids, counts, heard_ids, strict=True)]
    return neighbours_head(loop, t) + b",".join(entries) + b"]}"


def neighbours_head(loop: int, t: float) -> bytes:
    """What every ``/swarm/neighbours`` message starts with (its body follows)."""
    t_text = repr(t) if type(t) is float else json.dumps(t)  # what json.dumps writes
    return b'{"loop":%d,"t":%b,"neighbours":[' % (int(loop), t_text.encode())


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
    return neighbours_head(loop, t) + ",".join(parts).encode() + b"]}"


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


def event_dict(t: float, kind: str, uav_id: int | None, detail: str) -> dict[str, Any]:
    """One event as every run keeps it: an entry of ``SimResult.events``, of the launcher's
    events and of the recording's ``/swarm/events`` (``event_json`` writes it)."""
    return {"t": t, "kind": kind, "uav_id": uav_id, "detail": detail}


_EVENT_FMT: Final = '{"t":%s,"kind":%s,"uav_id":%s,"detail":%s}'
_STRING: Final = json.encoder.encode_basestring_ascii


def event_json(t: float, kind: str, uav_id: int | None, detail: str) -> bytes:
    """``/swarm/events``: ``{"t", "kind", "uav_id", "detail"}`` (``t`` finite: checked)."""
    plain = type(t) is float and type(kind) is str and type(detail) is str
    if plain and (uav_id is None or type(uav_id) is int):
        who = "null" if uav_id is None else str(uav_id)
        return (_EVENT_FMT % (repr(t), _STRING(kind), who, _STRING(detail))).encode()
    return dumps(event_dict(t, kind, uav_id, detail))


def heading_quaternion(vx: float, vy: float) -> tuple[float, float]:
    """(z, w) of the yaw-only orientation along the horizontal velocity, so Foxglove's pose
    arrow shows it; (0, 1) when standing still or not finite."""
    if not (math.isfinite(vx) and math.isfinite(vy)) or vx * vx + vy * vy < 1e-12:
        return 0.0, 1.0
    half = 0.5 * math.atan2(vy, vx)
    return math.sin(half), math.cos(half)


def headings(velocity: np.ndarray) -> tuple[list[float], list[float]]:
    """``heading_quaternion`` of every finite row (vx, vy) of ``velocity``: the same floats
    (math's functions through ``map``, no Python call per UAV)."""
    vx, vy = velocity[:, 0], velocity[:, 1]
    half = [0.5 * a for a in map(math.atan2, vy.tolist(), vx.tolist())]
    qz, qw = list(map(math.sin, half)), list(map(math.cos, half))
    for k in np.flatnonzero(vx * vx + vy * vy < 1e-12).tolist():  # standing still
        qz[k], qw[k] = 0.0, 1.0
    return qz, qw


def _texts(qz: list[float], qw: list[float]) -> tuple[list[str], list[str]]:
    """The headings' float texts (``float_text.reprs``)."""
    both = reprs(np.array(qz + qw, np.float64))
    return both[: len(qz)], both[len(qz) :]


Headings = tuple[Sequence[str], Sequence[str]]
"""The texts of every row's heading (z, w), when already written (``loop_floats``)."""


def poses_array_json(
    ns: int,
    values: np.ndarray,
    point: Sequence[str],
    finite: bool | None = None,
    heading: Headings | None = None,
) -> bytes:
    """``/swarm/poses``: one ``foxglove.PosesInFrame`` of every row with a finite position, in
    the rows' order; the pose of each as in ``poses_json`` (``finite``: every value is)."""
    sec, nsec = divmod(ns, 1_000_000_000)
    if finite is None:
        finite = bool(np.isfinite(values[:, 0:5]).all())
    if finite:
        drawn, (qz, qw) = point, heading or _texts(*headings(values[:, 3:5]))
    else:
        keep = np.flatnonzero(np.isfinite(values[:, 0:3]).all(axis=1)).tolist()
        drawn = [point[k] for k in keep]
        rows = values[keep, 3:5].tolist()
        quaternions = [heading_quaternion(vx, vy) for vx, vy in rows]
        qz, qw = _texts([q[0] for q in quaternions], [q[1] for q in quaternions])
    body = repeated(_POSE, len(drawn), ",") % tuple(
        chain.from_iterable(zip(drawn, qz, qw, strict=True))
    )
    head = f'{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"frame_id":"{FRAME_ID}","poses":['
    return (head + body + "]}").encode()


def poses_json(
    ns: int,
    values: np.ndarray,
    point: Sequence[str],
    finite: bool | None = None,
    heading: Headings | None = None,
) -> list[bytes]:
    """One ``foxglove.PoseInFrame`` per row: true position, heading along the velocity
    (``finite``: every value is, None: look; ``heading``: its texts, when written)."""
    sec, nsec = divmod(ns, 1_000_000_000)
    if not len(point):
        return []
    if finite or (finite is None and np.isfinite(values[:, 0:5]).all()):
        qz, qw = heading or _texts(*headings(values[:, 3:5]))
        body = repeated(_POSE_BODY, len(point), SEP) % tuple(
            chain.from_iterable(zip(point, qz, qw, strict=True))
        )
        head = _POSE_HEAD % (sec, nsec)
        return (head + body.replace(SEP, SEP + head)).encode().split(SEP.encode())
    out = []
    rows_ok = np.isfinite(values[:, 0:3]).all(axis=1).tolist()
    for ok, p, (x, y, z, vx, vy) in zip(rows_ok, point, values[:, 0:5].tolist(), strict=True):
        z_, w_ = heading_quaternion(vx, vy)
        if ok:
            out.append((_POSE_FMT % (sec, nsec, p, repr(z_), repr(w_))).encode())
        else:
            orientation = {"x": 0.0, "y": 0.0, "z": z_, "w": w_}
            pose = {"position": vec((x, y, z)), "orientation": orientation}
            out.append(dumps({"timestamp": {"sec": sec, "nsec": nsec}, "frame_id": FRAME_ID,
                              "pose": pose}))  # fmt: skip
    return out


def events_json(events: Sequence[Mapping[str, Any]]) -> list[bytes]:
    """``event_json`` of each entry (``t``, ``kind``, ``uav_id``, ``detail``; ``t`` finite):
    the same bytes, without a call per event (thousands a loop at take-off, ~2,600 a loop in
    a gathered 1000-UAV swarm): one ``%`` of the repeated format over the whole batch."""
    if not events:
        return []
    ts = [e["t"] for e in events]
    kinds = [e["kind"] for e in events]
    uavs = [e["uav_id"] for e in events]
    details = [e["detail"] for e in events]
    str_type, float_type, int_type = str, float, int
    plain = (
        all([type(t) is float_type for t in ts])
        and all([type(k) is str_type for k in kinds])
        and all([type(d) is str_type for d in details])
        and all([u is None or type(u) is int_type for u in uavs])
    )
    if not plain:
        return _events_one_by_one(events)
    who = ["null" if u is None else str(u) for u in uavs] if None in uavs else map(str, uavs)
    fields = zip(map(repr, ts), map(_STRING, kinds), who, map(_STRING, details), strict=True)
    # json's ASCII encoder writes a newline as \n: a raw one only separates the texts.
    text = SEP.join([_EVENT_FMT] * len(events)) % tuple(chain.from_iterable(fields))
    return text.encode().split(SEP.encode())


def _events_one_by_one(events: Sequence[Mapping[str, Any]]) -> list[bytes]:
    """``events_json`` of a batch holding an entry that is not plain (an int time, a bool
    UAV id, ...): each plain one by its f-string, the others through ``event_json``."""
    texts: list[str] = []
    append, string = texts.append, _STRING
    last_t: object = None
    head = ""
    for e in events:
        t, kind, uav, detail = e["t"], e["kind"], e["uav_id"], e["detail"]
        if (
            type(t) is not float
            or type(kind) is not str
            or type(detail) is not str
            or not (uav is None or type(uav) is int)
        ):
            append(event_json(t, kind, uav, detail).decode())
            continue
        if t is not last_t:  # by identity: 0.0 and -0.0 are equal but written apart
            head, last_t = '{"t":' + repr(t) + ',"kind":', t
        who = "null" if uav is None else str(uav)
        append(f'{head}{string(kind)},"uav_id":{who},"detail":{string(detail)}}}')
    if not texts:
        return []
    # json's ASCII encoder writes a newline as \\n: a raw one only separates the texts.
    return SEP.join(texts).encode().split(SEP.encode())
