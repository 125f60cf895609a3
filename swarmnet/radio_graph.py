"""The radio graph as Foxglove scene entities: who hears whom this loop, and radio events.

``RadioGraph.loop`` turns one loop's true positions and neighbour sets into one
``foxglove.SceneUpdate`` (JSON) for the ``/swarm/radio`` topic, drawn by Foxglove's 3D panel
over the trees, goal and UAV poses of ``/swarm/scene`` and ``/uav/<id>/pose``:

``links``            one entity, replaced every loop, three line lists: green, the two UAVs
                     heard each other this loop (new odometry arrived through the radio);
                     orange, only one heard the other (loss, range edge, delay); grey, a
                     neighbour still held from an earlier loop but not heard in this one;
``lost/<ns>``        red lines for the links that were there the loop before and are gone now
                     (range, loss, a partition); kept ``lost_lifetime_s`` so they can be seen;
``radio_event/<ns>/<n>``  a radio event (``RadioEvent.describe()`` text, e.g. ``partition
                     [0,1,2] [3,4]``, ``blackout UAV 3``): a red line for every link the event
                     cuts (the pairs across the partition's groups, the blacked-out UAV's links
                     of the loop before) and the event's text above the UAVs it touches; kept
                     ``event_lifetime_s``.

Each line list holds every UAV it touches once (``points``, ascending id) and its segments as
pairs of ``indices`` into them. This module is the definition, kept plain; the recorder writes
the same text from arrays (``swarmnet.record.graph_arrays``, ~50x cheaper at 1000 UAVs).

Pure: no clock and no I/O; the caller passes the stamp (Unix ns, the recording's time base).
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Final

from swarmnet.core.types import Vec3

TOPIC_RADIO: Final = "/swarm/radio"
FRAME_ID: Final = "world"

LINE_LIST: Final = 2
"""``foxglove.LinePrimitive.type``: every two points are one segment."""
MUTUAL: Final = {"r": 0.2, "g": 0.8, "b": 0.3, "a": 0.8}
ONE_WAY: Final = {"r": 1.0, "g": 0.6, "b": 0.1, "a": 0.9}
HELD: Final = {"r": 0.6, "g": 0.6, "b": 0.6, "a": 0.5}
CUT: Final = {"r": 0.9, "g": 0.1, "b": 0.1, "a": 1.0}
_WHITE: Final = {"r": 1.0, "g": 1.0, "b": 1.0, "a": 1.0}
_IDENTITY: Final = {
    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
}
TEXT_ABOVE_M: Final = 3.0
"""A radio event's label floats this far above the UAVs it concerns."""

Pair = tuple[int, int]
"""An unordered link (smaller id first)."""


def stamp(ns: int) -> dict[str, int]:
    """Unix nanoseconds as a Foxglove ``Timestamp`` (``sec``, ``nsec``)."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _duration(seconds: float) -> dict[str, int]:
    ns = round(seconds * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def entity(
    ns: int,
    ident: str,
    *,
    lifetime_s: float = 0.0,
    lines: Sequence[dict[str, Any]] = (),
    texts: Sequence[dict[str, Any]] = (),
) -> dict[str, Any]:
    """A ``foxglove.SceneEntity`` in frame ``world`` with every field present (lifetime 0:
    until replaced by an entity of the same id)."""
    return {
        "timestamp": stamp(ns),
        "frame_id": FRAME_ID,
        "id": ident,
        "lifetime": _duration(lifetime_s),
        "frame_locked": False,
        "metadata": [],
        "arrows": [],
        "cubes": [],
        "spheres": [],
        "cylinders": [],
        "lines": list(lines),
        "triangles": [],
        "texts": list(texts),
        "models": [],
    }


def _point(p: Vec3) -> dict[str, float]:
    # Exactly the numbers of /swarm/states: zstd then finds them in the same chunk (rounding
    # to millimetres made the file 2 % larger, not smaller).
    return {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}


def line_list(
    pairs: Iterable[Pair],
    positions: Mapping[int, Vec3],
    color: Mapping[str, float],
    thickness_px: float,
) -> dict[str, Any]:
    """One ``foxglove.LinePrimitive`` (LINE_LIST) with a segment per pair, screen-pixel wide.

    Each UAV of the pairs is one point (ascending id) and the segments are pairs of
    ``indices`` into them: a UAV with 20 links is written once, not 20 times (record format 3;
    before, every segment repeated its two points and ``indices`` was empty)."""
    pairs = list(pairs)
    used = sorted({uav for pair in pairs for uav in pair})
    at = {uav: k for k, uav in enumerate(used)}
    return {
        "type": LINE_LIST,
        "pose": _IDENTITY,
        "thickness": thickness_px,
        "scale_invariant": True,
        "points": [_point(positions[uav]) for uav in used],
        "color": dict(color),
        "colors": [],
        "indices": [at[uav] for pair in pairs for uav in pair],
    }


def links(
    neighbours: Mapping[int, Sequence[int]], positions: Mapping[int, object]
) -> tuple[list[Pair], list[Pair]]:
    """(mutual, one-way) links, sorted: ``neighbours[i]`` are the UAVs whose odometry i holds.

    Only UAVs with a position this loop count (a dead UAV's stale entries are not drawn).
    """
    heard = {
        (i, j)
        for i, ids in neighbours.items()
        if i in positions
        for j in ids
        if j != i and j in positions
    }
    mutual = sorted((i, j) for i, j in heard if i < j and (j, i) in heard)
    one_way = sorted((min(i, j), max(i, j)) for i, j in heard if (j, i) not in heard)
    return mutual, one_way


def classify(
    neighbours: Mapping[int, Sequence[int]],
    heard: Mapping[int, Sequence[int]] | None,
    positions: Mapping[int, object],
    table: tuple[list[Pair], list[Pair]] | None = None,
) -> tuple[list[Pair], list[Pair], list[Pair]]:
    """(heard both ways, heard one way, held but not heard) links of one loop, sorted.

    ``table``: ``links(neighbours, positions)`` if already known."""
    table_mutual, table_one_way = links(neighbours, positions) if table is None else table
    if heard is None:
        return list(table_mutual), list(table_one_way), []
    mutual, one_way = links(heard, positions)
    held = sorted((set(table_mutual) | set(table_one_way)) - set(mutual) - set(one_way))
    return mutual, one_way, held


_GROUP = re.compile(r"\[([0-9,\s]*)\]")
_BLACKOUT = re.compile(r"^blackout UAV (\d+)$")


def cut_by(detail: str, linked: set[Pair]) -> tuple[list[Pair], set[int]] | None:
    """(links of ``linked`` that radio event ``detail`` cuts, UAVs it names); None if it names
    none (``heal``, ``set ...``) or was refused."""
    if "refused" in detail:
        return None
    if detail.startswith("partition "):
        groups = [
            {int(x) for x in m.group(1).split(",") if x.strip()} for m in _GROUP.finditer(detail)
        ]
        group_of = {uav: k for k, g in enumerate(groups) for uav in g}
        named = set(group_of)
        # A UAV in no group is cut off from everyone (the channel's rule for partitions).
        cut = [
            (a, b) for a, b in sorted(linked) if group_of.get(a, -1 - a) != group_of.get(b, -1 - b)
        ]
        return cut, named
    m = _BLACKOUT.match(detail)
    if m:
        uav = int(m.group(1))
        return [p for p in sorted(linked) if uav in p], {uav}
    return None


def _compact(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))


class RadioGraph:
    """Builds the ``/swarm/radio`` message of each loop (see the module docstring)."""

    def __init__(self, *, lost_lifetime_s: float = 1.0, event_lifetime_s: float = 3.0) -> None:
        self.lost_lifetime_s = lost_lifetime_s
        self.event_lifetime_s = event_lifetime_s
        self._before: set[Pair] = set()
        self._events: list[str] = []

    def event(self, detail: str) -> None:
        """A radio event happened: it is drawn with the next loop's positions."""
        self._events.append(detail)

    def loop(
        self,
        ns: int,
        positions: Mapping[int, Vec3],
        neighbours: Mapping[int, Sequence[int]],
        heard: Mapping[int, Sequence[int]] | None = None,
    ) -> bytes:
        """The ``foxglove.SceneUpdate`` (JSON) of one loop at Unix time ``ns``.

        ``neighbours[i]``: the UAVs in i's neighbour table; ``heard[i]``: those whose new
        odometry reached i this loop (None: all of the table, as recordings without it).
        """
        table_mutual, table_one_way = links(neighbours, positions)
        mutual, one_way, held = classify(
            neighbours, heard, positions, (table_mutual, table_one_way)
        )
        now = set(table_mutual) | set(table_one_way)
        entities: list[dict[str, Any]] = []
        lost = sorted(p for p in self._before - now if p[0] in positions and p[1] in positions)
        if lost:
            entities.append(
                entity(
                    ns,
                    f"lost/{ns}",
                    lifetime_s=self.lost_lifetime_s,
                    lines=[line_list(lost, positions, CUT, 4.0)],
                )
            )
        entities += self.take_event_entities(ns, self._before, positions)
        self._before = now
        lines = [
            line_list(mutual, positions, MUTUAL, 2.0),
            line_list(one_way, positions, ONE_WAY, 2.0),
            line_list(held, positions, HELD, 2.0),
        ]
        entities.insert(0, entity(ns, "links", lines=lines))
        return _compact({"deletions": [], "entities": entities}).encode()

    def take_event_entities(
        self, ns: int, before: set[Pair], positions: Mapping[int, Vec3]
    ) -> list[dict[str, Any]]:
        """The entities of the radio events since the last loop (``before``: the links of
        the loop before), and forget them."""
        events, self._events = self._events, []
        return [self._event_entity(ns, n, d, before, positions) for n, d in enumerate(events)]

    def _event_entity(
        self, ns: int, n: int, detail: str, before: set[Pair], positions: Mapping[int, Vec3]
    ) -> dict[str, Any]:
        known = {p for p in before if p[0] in positions and p[1] in positions}
        found = cut_by(detail, known)
        cut, named = found if found is not None else ([], set())
        about = [positions[u] for u in sorted(named) if u in positions] or list(positions.values())
        lines = [line_list(cut, positions, CUT, 5.0)] if cut else []
        texts = []
        if about:
            cx = sum(p[0] for p in about) / len(about)
            cy = sum(p[1] for p in about) / len(about)
            top = max(p[2] for p in about) + TEXT_ABOVE_M
            texts.append(
                {
                    "pose": {
                        "position": {"x": cx, "y": cy, "z": top},
                        "orientation": _IDENTITY["orientation"],
                    },
                    "billboard": True,
                    "font_size": 14.0,
                    "scale_invariant": True,
                    "color": _WHITE,
                    "text": f"radio: {detail}",
                }
            )
        return entity(
            ns,
            f"radio_event/{ns}/{n}",
            lifetime_s=self.event_lifetime_s,
            lines=lines,
            texts=texts,
        )
