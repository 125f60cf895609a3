"""A loop's neighbour tables and heard lists for the recorder, as ``IdLists``.

``RecordLists.of_loop`` builds both from the engine's arrays (~30 numpy calls: 44 us a loop
at 9 UAVs, 0.5 ms at 100). A flock over a lossless radio has the same tables and hears the
same senders loop after loop (forest9_3d's 9 and 100 UAVs: every loop), so when every input
array is byte for byte the loop before's, the loop before's ``IdLists`` are handed over again:
the same lists, and the recorder then sees at once that they did not change
(``swarmnet.record.unchanged``). Above ``CHECK_ENTRIES`` table entries the check is not made:
a large swarm's tables change every loop and copying them to compare would cost more.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmnet.record.link_keys import IdLists

_SHIFT = 32
_LOW = (1 << _SHIFT) - 1  # ids are 0..9999 (transport), receivers indices below 2^31

CHECK_ENTRIES = 20_000
"""Up to this many neighbour-table entries (100 UAVs all in range: 9,900) a loop's inputs are
compared with the loop before's."""


class RecordLists:
    """``of_loop``: (neighbour tables, heard lists) of one loop, in ``ids`` order."""

    def __init__(self, ids: Sequence[int], sorted_ids: np.ndarray) -> None:
        """``ids``: the UAVs in the engine's order; ``sorted_ids[r]``: the id of rank ``r``."""
        self._ids = tuple(ids)
        self._id_array = np.asarray(ids, np.int64)
        self._sorted_ids = sorted_ids
        self._inputs: tuple[bytes, ...] | None = None
        self._lists: tuple[IdLists, IdLists] | None = None

    def of_loop(
        self,
        key: np.ndarray,
        n: int,
        counts: np.ndarray,
        receiver: np.ndarray,
        sender: np.ndarray,
        accepted: np.ndarray,
    ) -> tuple[IdLists, IdLists]:
        """The lists of a loop: table entry k of owner row i names rank ``key[k] % n`` (rows
        of ``counts[i]`` entries each); frame j came to ``receiver[j]`` from ``sender[j]``
        (indices in ``ids`` order), ``accepted[j]`` whether the table took it."""
        inputs = None
        if len(key) <= CHECK_ENTRIES:
            inputs = tuple(a.tobytes() for a in (key, counts, receiver, sender, accepted))
            if inputs == self._inputs and self._lists is not None:
                return self._lists
        ids = self._ids
        bounds = np.zeros(len(ids) + 1, np.int64)
        np.cumsum(counts, out=bounds[1:])
        neighbours = IdLists.of_rows(ids, bounds, self._sorted_ids[key % n])
        # Whom each UAV took a frame from this loop, each sender once, in ascending id: the
        # pairs as one key each, (receiver, sender id) in order. Frames come by receiver and
        # mostly in sender order already, so the keys are seldom sorted (a lexsort of the
        # two columns was 10 ms a loop at 1000 UAVs, 207,000 frames).
        rows = np.flatnonzero(accepted)
        pair = (receiver[rows].astype(np.int64) << _SHIFT) | self._id_array[sender[rows]]
        if len(pair) > 1 and not bool((pair[1:] >= pair[:-1]).all()):
            pair = np.sort(pair)
        first = np.ones(len(pair), bool)
        np.not_equal(pair[1:], pair[:-1], out=first[1:])
        pair = pair[first]
        to, sender_id = pair >> _SHIFT, pair & _LOW
        heard_bounds = np.zeros(len(ids) + 1, np.int64)
        np.cumsum(np.bincount(to, minlength=len(ids)), out=heard_bounds[1:])
        heard = IdLists.of_rows(ids, heard_bounds, sender_id)
        self._inputs, self._lists = inputs, (neighbours, heard)
        return neighbours, heard
