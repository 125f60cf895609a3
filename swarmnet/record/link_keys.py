"""Id lists and links as int64 keys: what the recorder's radio graph computes with.

A link is one int64 key, ``lo << 32 | hi`` for an unordered pair (smaller id first),
``src << 32 | dst`` for a directed one, and sorting keys sorts pairs the way ``sorted`` sorts
tuples of ids. ``IdLists`` holds one id list per UAV (neighbour tables, whom each heard) flat;
the functions below rank ids, find the directed links of lists and split them into mutual and
one-way links (``radio_graph.links`` on arrays: ``swarmnet.record.graph_arrays`` uses them).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import chain
from typing import Final

import numpy as np

from swarmnet.radio_graph import Pair
from swarmnet.record import text_compiled

SHIFT: Final = 32
MAX_ID: Final = (1 << 31) - 1
"""A link key holds two ids of 32 bits each; the transport's ids are 0..9999."""


@dataclass(frozen=True)
class IdLists:
    """One id list per UAV (a neighbour table, whom it heard), flat: ``owners[k]``'s list is
    ``ids[bounds[k]:bounds[k + 1]]``, in its own order; ``owners`` ascending, unique."""

    owners: np.ndarray  # (K,) int64
    bounds: np.ndarray  # (K + 1,) int64
    ids: np.ndarray  # (E,) int64

    @classmethod
    def from_mapping(cls, lists: Mapping[int, Sequence[int]]) -> IdLists:
        """The lists of ``{uav: ids}`` (keys sorted, each list kept in its order)."""
        owners = sorted(int(u) for u in lists)
        sizes = [len(lists[u]) for u in owners]
        bounds = np.zeros(len(owners) + 1, np.int64)
        np.cumsum(sizes, out=bounds[1:])
        flat = chain.from_iterable(lists[u] for u in owners)
        ids = np.fromiter(flat, np.int64, count=int(bounds[-1]))
        return cls(np.asarray(owners, np.int64), bounds, ids)

    @classmethod
    def of_rows(cls, owners: Sequence[int], bounds: np.ndarray, ids: np.ndarray) -> IdLists:
        """The lists of ``owners[k]``: ``ids[bounds[k]:bounds[k + 1]]``, owners in any order."""
        owner = np.asarray(owners, np.int64)
        bounds, ids = np.asarray(bounds, np.int64), np.asarray(ids, np.int64)
        if len(owner) < 2 or bool((owner[1:] > owner[:-1]).all()):
            return cls(owner, bounds, ids)
        flat, b = ids.tolist(), bounds.tolist()
        return cls.from_mapping({u: flat[b[k] : b[k + 1]] for k, u in enumerate(owner.tolist())})

    def equals(self, other: IdLists) -> bool:
        """The same owners and lists, in the same order (sizes first, then memcmp: cheaper
        than ``array_equal`` at every size)."""
        return (
            self.ids.shape == other.ids.shape
            and self.bounds.tobytes() == other.bounds.tobytes()
            and self.owners.tobytes() == other.owners.tobytes()
            and self.ids.tobytes() == other.ids.tobytes()
        )

    def sources(self) -> np.ndarray:
        """(E,) the owner of each entry of ``ids``."""
        return np.repeat(self.owners, np.diff(self.bounds))

    def lists(self) -> dict[int, list[int]]:
        """Back to ``{uav: ids}``."""
        flat, b = self.ids.tolist(), self.bounds.tolist()
        return {u: flat[b[k] : b[k + 1]] for k, u in enumerate(self.owners.tolist())}


DENSE_IDS: Final = 1 << 20
"""Ids below this are ranked through a lookup table (one gather), larger ones by search."""


class Ranks:
    """Each id's index in ``known`` (ascending, unique ids), -1 for one not in it."""

    def __init__(self, known: np.ndarray, *lookups: np.ndarray) -> None:
        """``lookups``: the id arrays that will be ranked (their range sizes the table);
        raises ``ValueError`` unless every id fits a link key (0..2^31 - 1)."""
        low, top = 0, -1
        for a in (known, *lookups):
            if len(a):
                low, top = min(low, int(a.min())), max(top, int(a.max()))
        if low < 0 or top > MAX_ID:
            raise ValueError(f"UAV ids must be 0..{MAX_ID}, got {low}..{top}")
        self.known = known
        self._table: np.ndarray | None = None
        if top < DENSE_IDS:
            self._table = np.full(top + 1, -1, np.int64)
            self._table[known] = np.arange(len(known))

    @property
    def table(self) -> np.ndarray | None:
        """The dense lookup table (id -> rank, -1: not known), or None (ids too large)."""
        return self._table

    def __call__(self, ids: np.ndarray) -> np.ndarray:
        if self._table is not None:
            return self._table[ids]
        at = np.searchsorted(self.known, ids)
        found = member(ids, self.known)
        return np.where(found, at, -1)


def member(values: np.ndarray, sorted_unique: np.ndarray) -> np.ndarray:
    """(len(values),) bool: which of ``values`` are in ``sorted_unique``."""
    if len(sorted_unique) == 0:
        return np.zeros(len(values), bool)
    at = np.searchsorted(sorted_unique, values)
    np.minimum(at, len(sorted_unique) - 1, out=at)
    return sorted_unique[at] == values


def unique(keys: np.ndarray) -> np.ndarray:
    """Sorted unique ``keys`` (``np.unique``'s hash path is ~15x slower on these int64 keys).
    Keys already strictly ascending (a table's entries by owner, then id) are not sorted."""
    if len(keys) < 2 or bool((keys[1:] > keys[:-1]).all()):
        return keys
    keys = np.sort(keys)
    keep = np.ones(len(keys), bool)
    np.not_equal(keys[1:], keys[:-1], out=keep[1:])
    return keys[keep]


def union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sorted unique keys in ``a`` or ``b``."""
    return unique(np.concatenate([a, b]))


DENSE_PAIRS: Final = 1 << 24
"""Up to this many rank pairs, pair keys are looked up in a bitmap (16 MB at most)."""


def contains(keys: np.ndarray, values: np.ndarray, m: int) -> np.ndarray:
    """Which ``values`` are in sorted unique ``keys``; both rank-pair keys of ranks < ``m``.
    A bitmap of the m x m pairs is one scatter and one gather; a search is ~10x slower."""
    if m * m > DENSE_PAIRS:
        return member(values, keys)
    if len(keys) + len(values) >= text_compiled.MIN_COMPILED:
        twin = text_compiled.kernel("contains_dense")
        if twin is not None:
            found: np.ndarray = twin(keys, values, m)
            return found
    bitmap = np.zeros(m * m, bool)
    bitmap[(keys >> SHIFT) * m + (keys & MAX_ID)] = True
    return bitmap[(values >> SHIFT) * m + (values & MAX_ID)]


def minus(a: np.ndarray, b: np.ndarray, m: int) -> np.ndarray:
    """The keys of sorted unique ``a`` not in sorted unique ``b`` (ranks < ``m``), sorted."""
    return a[~contains(b, a, m)]


def directed(lists: IdLists, rank: Ranks) -> np.ndarray:
    """Sorted unique directed keys ``rank(i) << 32 | rank(j)``: i holds (or heard) j, both
    known, i != j. Ranks sort as ids do, so keys sort as the pairs of ids."""
    if rank.table is not None and len(lists.ids) >= text_compiled.MIN_COMPILED:
        twin = text_compiled.kernel("directed_keys")
        if twin is not None:
            keys: np.ndarray = twin(lists.owners, lists.bounds, lists.ids, rank.table)
            return keys
    src, dst = rank(lists.sources()), rank(lists.ids)
    keep = (src >= 0) & (dst >= 0) & (src != dst)
    if not keep.all():  # usually every entry is kept: no copies then
        src, dst = src[keep], dst[keep]
    return unique((src << SHIFT) | dst)


def split(keys: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """(mutual, one-way) unordered keys, each sorted, of sorted unique directed ``keys`` of
    ranks < ``m``: ``radio_graph.links``. A large graph in a run that loaded numba: the
    compiled twin (``text_compiled.split_links``, the same keys)."""
    if m * m <= DENSE_PAIRS and len(keys) >= text_compiled.MIN_COMPILED:
        twin = text_compiled.kernel("split_links")
        if twin is not None:
            mutual, one_way = twin(keys, m)
            return mutual, one_way
    a, b = keys >> SHIFT, keys & MAX_ID
    if m * m > DENSE_PAIRS:
        both = member((b << SHIFT) | a, keys)
    else:  # contains() on the ranks themselves: fewer passes over the (E,) arrays
        bitmap = np.zeros(m * m, bool)
        bitmap[a * m + b] = True
        both = bitmap[b * m + a]
    mutual = keys[both & (a < b)]
    one_way = ~both
    if not one_way.any():  # a symmetric graph (every link heard both ways): the usual loop
        return mutual, np.zeros(0, np.int64)
    a, b = a[one_way], b[one_way]
    return mutual, np.sort((np.minimum(a, b) << SHIFT) | np.maximum(a, b))


def pairs_of(keys: np.ndarray) -> list[Pair]:
    """Unordered keys as ``(lo, hi)`` tuples."""
    return list(zip((keys >> SHIFT).tolist(), (keys & MAX_ID).tolist(), strict=True))


Lists = Mapping[int, Sequence[int]]
"""``{uav: ids}``: a small swarm's lists."""


def as_dicts(table: IdLists | Lists, heard: IdLists | Lists | None) -> tuple[Lists, Lists | None]:
    """A small swarm's lists as ``{uav: ids}`` dicts."""
    if isinstance(table, IdLists):
        table = table.lists()
    if isinstance(heard, IdLists):
        heard = heard.lists()
    return table, heard


def as_arrays(
    table: IdLists | Lists, heard: IdLists | Lists | None
) -> tuple[IdLists, IdLists | None]:
    """A large swarm's lists as ``IdLists``; ``heard`` equal to ``table`` (every neighbour
    heard this loop, the usual loop of a lossless radio) is returned as ``table`` itself, so
    the text and the links of the lists are made once (``neighbours_json``, the graph)."""
    if not isinstance(table, IdLists):
        table = IdLists.from_mapping(table)
    if heard is not None and not isinstance(heard, IdLists):
        heard = IdLists.from_mapping(heard)
    if heard is not None and heard.equals(table):
        heard = table
    return table, heard
