"""The recorder's radio graph (``/swarm/radio``) from id arrays: what ``RadioGraph`` writes.

``swarmnet.radio_graph.RadioGraph`` is the definition (dicts of ids, sets of pairs; the replay
and the plots use its ``links``/``classify``). At 1000 UAVs its sets of pairs cost ~230 ms a
loop, so the recorder builds the same message from arrays of link keys
(``swarmnet.record.link_keys``). The text
is the one ``RadioGraph.loop`` writes (``tests/property/test_record_arrays.py`` compares them
on random graphs); radio events, rare, go through ``RadioGraph``'s own code.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Final

import numpy as np

from swarmnet.core.types import Vec3
from swarmnet.radio_graph import (
    CUT,
    HELD,
    MUTUAL,
    ONE_WAY,
    Pair,
    RadioGraph,
    entity,
    line_list,
)
from swarmnet.record.link_keys import (
    MAX_ID,
    SHIFT,
    IdLists,
    Ranks,
    directed,
    minus,
    pairs_of,
    split,
    union,
)
from swarmnet.record.numbers import int_text


def _compact(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"))


def _line_pieces(color: Mapping[str, float], thickness_px: float) -> tuple[str, str, str]:
    """(up to the points, between the points and the indices, after the indices)."""
    text = _compact(line_list((), {}, color, thickness_px))
    head, rest = text.split('"points":[]')
    middle, tail = rest.split('"indices":[]')
    return head + '"points":[', "]" + middle + '"indices":', tail


_LINES: Final = {
    "mutual": _line_pieces(MUTUAL, 2.0),
    "one_way": _line_pieces(ONE_WAY, 2.0),
    "held": _line_pieces(HELD, 2.0),
    "lost": _line_pieces(CUT, 4.0),
}
_MARK: Final = "\x00LINES\x00"


def _entity_pieces(ident: str, lifetime_s: float) -> tuple[str, str, str]:
    """(before the stamp, between the stamp and the lines, after the lines) of an entity."""
    text = _compact(entity(0, ident, lifetime_s=lifetime_s, lines=[{}]))
    text = text.replace('"lines":[{}]', '"lines":[' + _MARK + "]")
    head, rest = text.split('{"sec":0,"nsec":0}', 1)
    middle, tail = rest.split(_MARK)
    return head, middle, tail


Lines = list[tuple[str, list[int], str]]
"""A loop's line lists: (kind, the ranks of the UAVs drawn, ascending, the ``indices`` text)."""


class ArrayRadioGraph:
    """``RadioGraph`` for the recorder: ``loop`` takes the known UAVs and id lists as arrays."""

    def __init__(self, *, lost_lifetime_s: float = 1.0, event_lifetime_s: float = 3.0) -> None:
        # The reference graph draws the radio events (its own text) from the same links.
        self._reference = RadioGraph(
            lost_lifetime_s=lost_lifetime_s, event_lifetime_s=event_lifetime_s
        )
        # The links of the loop before, as id keys (the array path) or pairs (the small one);
        # None: they are ``_ranked``'s (the known ids, the keys in their ranks), made id keys
        # only when asked (a loop of the same known UAVs uses the ranks as they are).
        self._before: np.ndarray | set[Pair] | None = np.zeros(0, np.int64)
        self._ranked: tuple[np.ndarray, np.ndarray] = (np.zeros(0, np.int64),) * 2
        self._lines: Lines = []
        self._links = _entity_pieces("links", 0.0)
        self._lost_lifetime_s = lost_lifetime_s
        self._events = False

    @property
    def has_events(self) -> bool:
        """Radio events wait to be drawn with the next loop."""
        return self._events

    def event(self, detail: str) -> None:
        """A radio event happened: it is drawn with the next loop's positions."""
        self._reference.event(detail)
        self._events = True

    def loop(
        self,
        ns: int,
        known: np.ndarray,
        points: Sequence[str],
        table: IdLists | Mapping[int, Sequence[int]] | None,
        heard: IdLists | Mapping[int, Sequence[int]] | None,
        positions: Callable[[], Mapping[int, Vec3]],
    ) -> bytes:
        """The ``/swarm/radio`` message of one loop at Unix time ``ns``.

        ``table`` and ``heard`` as ``IdLists`` or (a small swarm) ``{uav: ids}`` dicts.
        ``known``: the ids with a finite position this loop, ascending and unique;
        ``points[k]`` the JSON point (``{"x":..,"y":..,"z":..}``) of ``known[k]``; ``table``:
        every UAV's neighbour table; ``heard``: whom each heard this loop (None: a recording
        without it); ``positions()``: ``{id: position}`` of the known UAVs in the samples'
        order, asked only in a loop with radio events (the order of ``RadioGraph``'s sums).
        ``table`` None: the known UAVs and both lists are the loop before's (the same links,
        none lost; only the positions are new), and no radio event waits. ``heard is table``
        (the recorder passes it so when the two are equal): every link of the tables was
        heard, none is held.
        """
        sec, nsec = divmod(ns, 1_000_000_000)
        stamp_text = f'{{"sec":{sec},"nsec":{nsec}}}'  # _compact(stamp(ns))
        lost: tuple[list[int], str] | None = None
        events: list[dict[str, Any]] = []
        if table is None:
            assert not self._events, "a loop with radio events needs its lists"
        elif not isinstance(table, IdLists) or not (heard is None or isinstance(heard, IdLists)):
            assert not isinstance(table, IdLists) and not isinstance(heard, IdLists)
            lost, events = self._small(ns, known, table, heard, positions)
        else:
            lost, events = self._arrays(ns, known, table, heard, positions)
        head, middle, tail = self._links
        lines = ",".join(_line_text(kind, picks, at, points) for kind, picks, at in self._lines)
        text = [head, stamp_text, middle, lines, tail]
        if lost is not None:
            lost_head, lost_middle, lost_tail = _entity_pieces(f"lost/{ns}", self._lost_lifetime_s)
            line = _line_text("lost", *lost, points)
            text += [",", lost_head, stamp_text, lost_middle, line, lost_tail]
        for e in events:
            text += [",", _compact(e)]
        return ('{"deletions":[],"entities":[' + "".join(text) + "]}").encode()

    def _arrays(
        self,
        ns: int,
        known: np.ndarray,
        table: IdLists,
        heard: IdLists | None,
        positions: Callable[[], Mapping[int, Vec3]],
    ) -> tuple[tuple[list[int], str] | None, list[dict[str, Any]]]:
        """Sets the loop's lines from arrays; returns its lost links (None: none) and the
        radio events' entities."""
        ranked_before: np.ndarray | None = None
        lookups = [table.owners, table.ids]
        last_known = self._ranked[0]
        same_uavs = last_known.shape == known.shape and last_known.tobytes() == known.tobytes()
        if self._before is None and same_uavs:  # the same known UAVs: the same ranks
            ranked_before = self._ranked[1]
        if ranked_before is None:
            before = self._before_keys()
            lookups += [before >> SHIFT, before & MAX_ID]
        if heard is not None:
            lookups += [heard.owners, heard.ids]
        rank, m = Ranks(known, *lookups), len(known)
        table_mutual, table_one_way = split(directed(table, rank), m)
        ranked_now = union(table_mutual, table_one_way)
        if heard is None or heard is table:  # heard every neighbour: the table's links
            mutual, one_way, held = table_mutual, table_one_way, np.zeros(0, np.int64)
        else:
            mutual, one_way = split(directed(heard, rank), m)
            held = minus(ranked_now, union(mutual, one_way), m)
        # The links of the loop before, in this loop's ranks (those of UAVs still known).
        if ranked_before is None:
            a, b = rank(before >> SHIFT), rank(before & MAX_ID)
            keep = (a >= 0) & (b >= 0)
            ranked_before = (a[keep] << SHIFT) | b[keep]
        lost = minus(ranked_before, ranked_now, m)
        self._lines = [
            (kind, *_picks(keys, m))
            for kind, keys in (("mutual", mutual), ("one_way", one_way), ("held", held))
        ]
        events: list[dict[str, Any]] = []
        if self._events:
            self._events = False
            pairs = set(pairs_of(self._before_keys()))
            events = self._reference.take_event_entities(ns, pairs, positions())
        # Kept in ranks with the known ids: made id keys (the next loop's known UAVs, and so
        # its ranks, may differ) only when the next loop's known UAVs are not these.
        self._before, self._ranked = None, (known, ranked_now)
        return (_picks(lost, m) if len(lost) else None), events

    def _before_keys(self) -> np.ndarray:
        if self._before is None:
            known, ranked = self._ranked
            self._before = (known[ranked >> SHIFT] << SHIFT) | known[ranked & MAX_ID]
        if isinstance(self._before, set):
            pairs = sorted(self._before)
            a = np.array([p[0] for p in pairs], np.int64)
            b = np.array([p[1] for p in pairs], np.int64)
            self._before = (a << SHIFT) | b
        return self._before

    def _before_pairs(self) -> set[Pair]:
        if not isinstance(self._before, set):
            self._before = set(pairs_of(self._before_keys()))
        return self._before

    def _small(
        self,
        ns: int,
        known: np.ndarray,
        table: Mapping[int, Sequence[int]],
        heard: Mapping[int, Sequence[int]] | None,
        positions: Callable[[], Mapping[int, Vec3]],
    ) -> tuple[tuple[list[int], str] | None, list[dict[str, Any]]]:
        """``_arrays`` of a small swarm: ``radio_graph``'s sets of pairs; below ~30 UAVs
        numpy's per-call cost outweighs them."""
        rank = {u: k for k, u in enumerate(known.tolist())}
        table_mutual, table_one_way = _small_links(table, rank)
        now = set(table_mutual) | set(table_one_way)
        if heard is None:
            mutual, one_way, held = table_mutual, table_one_way, []
        else:
            mutual, one_way = _small_links(heard, rank)
            held = sorted(now.difference(mutual, one_way))
        before = self._before_pairs()
        lost = sorted(p for p in before - now if p[0] in rank and p[1] in rank)
        self._lines = [
            (kind, *_small_picks(pairs, rank))
            for kind, pairs in (("mutual", mutual), ("one_way", one_way), ("held", held))
        ]
        events: list[dict[str, Any]] = []
        if self._events:
            self._events = False
            events = self._reference.take_event_entities(ns, before, positions())
        self._before = now
        return (_small_picks(lost, rank) if lost else None), events


def _picks(keys: np.ndarray, m: int) -> tuple[list[int], str]:
    """The line list of the ranked ``keys``: each UAV once (by rank, i.e. ascending id), and a
    pair of indices into them per key (``radio_graph.line_list``)."""
    ends = np.empty(2 * len(keys), np.int64)
    ends[0::2], ends[1::2] = keys >> SHIFT, keys & MAX_ID
    used = np.zeros(m, bool)
    used[ends] = True
    # rank -> index among the used ranks (itself when every UAV has a link of this kind)
    local = ends if used.all() else (np.cumsum(used) - 1)[ends]
    indices = int_text(local, starts=False)[0][:-1].decode() if len(ends) else ""
    return np.flatnonzero(used).tolist(), indices


def _small_picks(pairs: Sequence[Pair], rank: Mapping[int, int]) -> tuple[list[int], str]:
    """``_picks`` for pairs of ids."""
    used = sorted({uav for pair in pairs for uav in pair})
    at = {uav: str(k) for k, uav in enumerate(used)}
    return [rank[uav] for uav in used], ",".join([at[uav] for pair in pairs for uav in pair])


def _line_text(kind: str, picks: list[int], indices: str, points: Sequence[str]) -> str:
    head, middle, tail = _LINES[kind]
    return head + ",".join([points[k] for k in picks]) + middle + "[" + indices + "]" + tail


def _small_links(
    lists: Mapping[int, Sequence[int]], known: Mapping[int, int]
) -> tuple[list[Pair], list[Pair]]:
    """``radio_graph.links`` with set operations in place of generators (the same pairs)."""
    directed = {(i, j) for i, ids in lists.items() if i in known for j in ids if j in known}
    directed.difference_update((i, i) for i in known)
    reverse = {(j, i) for i, j in directed}
    mutual = sorted([p for p in directed & reverse if p[0] < p[1]])
    one_way = sorted([(j, i) if i > j else (i, j) for i, j in directed - reverse])
    return mutual, one_way
