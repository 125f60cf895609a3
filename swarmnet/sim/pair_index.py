"""Where (receiver, sender) pair keys sit in the neighbour tables' sorted key array.

``NeighbourTables`` keeps its entries sorted by ``key = receiver * n + rank`` and looks up a
loop's deliveries (about every entry, 220,000 at 1000 UAVs) in it. A binary search of each
(``np.searchsorted``) took ~4.5 ms a loop there; a dense map of every possible key to its row
(n * n int32, 4 MB at 1000 UAVs), written again with one scatter when the key array changed,
takes one gather (keys no longer in the table are left in the map and caught by checking the
key at the row found). Above ``DENSE_MAX_PAIRS`` possible keys the map would cost too much
memory and the binary search is used; both give the same rows
(``tests/unit/test_sim_pair_index.py``).

``ProgressIndex`` is the same idea for the progress records that ``SwarmAgent._stalled``
keeps per pair ever heard (never forgotten): a record number per key, records appended.
"""

from __future__ import annotations

import numpy as np

DENSE_MAX_PAIRS = 1 << 24
"""Up to this many possible keys (4096 UAVs) the maps are dense: at most 64 MB each."""


class PairIndex:
    """Rows of keys in a sorted, duplicate-free key array that changes between calls."""

    def __init__(self, pairs: int, dense: bool | None = None) -> None:
        self.dense = pairs <= DENSE_MAX_PAIRS if dense is None else dense
        self._map = np.full(pairs if self.dense else 0, -1, np.int32)
        self._for: np.ndarray | None = None
        """The key array ``_map`` holds the rows of (replaced, never changed in place)."""

    def find(self, table: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(at, known) for ``keys``: ``known`` where a key is in ``table``, ``at`` its row
        there, else where it would be inserted (``np.searchsorted``'s left side)."""
        m = len(table)
        if not self.dense:
            at = np.searchsorted(table, keys)
            if not m:
                return at, np.zeros(len(keys), bool)
            known = (at < m) & (table[np.minimum(at, m - 1)] == keys)
            return at, known
        self._sync(table)
        at = self._map[keys].astype(np.int64)
        # A key the map does not hold any more may still point somewhere: checked.
        known = (at >= 0) & (at < m)
        known &= table[np.where(known, at, 0)] == keys if m else known
        if not known.all():
            missing = np.flatnonzero(~known)
            at[missing] = np.searchsorted(table, keys[missing])
        return at, known

    def _sync(self, table: np.ndarray) -> None:
        if table is self._for:
            return
        self._map[table] = np.arange(len(table), dtype=np.int32)
        self._for = table


class ProgressIndex:
    """A record number for every key ever asked for, the first time it is asked for."""

    def __init__(self, pairs: int, dense: bool | None = None) -> None:
        self.dense = pairs <= DENSE_MAX_PAIRS if dense is None else dense
        self._map = np.full(pairs if self.dense else 0, -1, np.int32)
        self._sorted_keys = np.zeros(0, np.int64)
        self._sorted_records = np.zeros(0, np.int64)
        self.size = 0
        """Records handed out so far (numbered 0 .. size - 1 in order of first sight)."""

    @property
    def map(self) -> np.ndarray:
        """The dense map (key -> record, -1 for none yet; empty unless ``dense``):
        ``table_kernel.neighbours_pass`` hands out records through it as ``records`` does."""
        return self._map

    def records(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(record of each of ``keys`` (each once), mask of the keys seen for the first
        time, whose records are new, numbered in the order of ``keys``)."""
        if self.dense:
            rec = self._map[keys].astype(np.int64)
            new = rec < 0
            if new.any():
                add = np.arange(self.size, self.size + int(new.sum()))
                rec[new] = add
                self._map[keys[new]] = add
                self.size += len(add)
            return rec, new
        at = np.searchsorted(self._sorted_keys, keys)
        size = len(self._sorted_keys)
        new = at == size
        if size:
            new |= self._sorted_keys[np.minimum(at, size - 1)] != keys
        rec = self._sorted_records[np.minimum(at, max(size - 1, 0))] if size else at.copy()
        if new.any():
            add = np.arange(self.size, self.size + int(new.sum()))
            rec = np.where(new, 0, rec)
            rec[new] = add
            self._sorted_keys = np.insert(self._sorted_keys, at[new], keys[new])
            self._sorted_records = np.insert(self._sorted_records, at[new], add)
            self.size += len(add)
        return rec, new
