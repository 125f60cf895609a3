"""The neighbour tables' columns as arrays: one sorted merge, row gathers and spare sets.

``NeighbourTables`` keeps eight columns (key, stamp, seq, position, velocity, goal distance,
received, order), sorted by key. What is here works on such columns and knows nothing of
hearing or pruning: :func:`merge_sorted` (a round in which every delivery is taken in, some
new, as one gather per column), :func:`row_view` (an (M, 3) column as M opaque elements, for
quick gathers), :func:`empty_columns` (room the compiled passes write into) and
:func:`by_receiver` (forgotten entries in the order the agents' dicts report them).
"""

from __future__ import annotations

import numpy as np

Columns = tuple[np.ndarray, ...]
"""(key, stamp, seq, position, velocity, goal distance, received, order)."""


def merge_sorted(
    table: Columns,
    keys: np.ndarray,
    at: np.ndarray,
    known: np.ndarray,
    columns: Columns,
    where: np.ndarray,
    now: float,
    inserted: int,
) -> Columns:
    """Every delivery taken in, some new: the table becomes the sorted union of the
    entries not heard now and the deliveries (ascending ``keys``, each once), what the
    updates and ``np.insert`` calls give, in one scatter per column.

    ``table``: the eight columns; ``columns``: the deliveries' (stamp, seq, position,
    velocity, goal distance); ``at``, ``known``: each delivery's row in the table and whether
    it holds the pair; ``where``: the deliveries' positions in the tick, ``inserted``: the
    insertion count before the tick (a new entry's ``order``)."""
    t_key, t_stamp, t_seq, t_position, t_velocity, t_goal, t_received, t_order = table
    stamp, seq, position, velocity, goal_distance = columns
    m, e = len(t_key), len(keys)
    kept = np.ones(m, bool)
    kept[at[known]] = False
    # A kept entry's place: kept entries before it plus deliveries with a smaller key
    # (at[j] <= i: keys[j] <= key[i], and never equal for a kept entry).
    before = np.cumsum(np.bincount(at, minlength=m + 1))[:m]
    old_rows = np.flatnonzero(kept)
    old_dest = np.arange(len(old_rows)) + before[old_rows]
    # A delivery's place: its rank plus the kept entries with a smaller key.
    kept_before = np.zeros(m + 1, np.int64)
    np.cumsum(kept, out=kept_before[1:])
    new_dest = np.arange(e) + kept_before[at]
    total = len(old_rows) + e
    order = np.where(known, t_order[np.minimum(at, max(m - 1, 0))] if m else 0,
                     inserted + where)  # fmt: skip

    if not len(old_rows):  # every entry heard again: the deliveries are the table
        return (keys, stamp, seq, position, velocity, goal_distance, np.full(e, now), order)
    # Each place's source among the deliveries, then the kept entries: one gather per
    # column (several times quicker than scattering into the places).
    source = np.empty(total, np.int64)
    source[new_dest] = np.arange(e)
    source[old_dest] = np.arange(e, total)

    def merged(old: np.ndarray, new: np.ndarray | float) -> np.ndarray:
        fresh = new if isinstance(new, np.ndarray) else np.full(e, new)
        both = np.concatenate([row_view(fresh), row_view(old).take(old_rows)])
        return both.take(source).view(old.dtype).reshape(total, *old.shape[1:])

    return (
        merged(t_key, keys), merged(t_stamp, stamp), merged(t_seq, seq),
        merged(t_position, position), merged(t_velocity, velocity),
        merged(t_goal, goal_distance), merged(t_received, now), merged(t_order, order),
    )  # fmt: skip


def empty_columns(size: int) -> list[np.ndarray]:
    """Empty columns (key, stamp, seq, position, velocity, goal distance, received, order)
    for ``size`` entries."""
    return [np.empty(size, np.int64), np.empty(size), np.empty(size, np.int64),
            np.empty((size, 3)), np.empty((size, 3)), np.empty(size), np.empty(size),
            np.empty(size, np.int64)]  # fmt: skip


def by_receiver(
    gone_key: np.ndarray, gone_order: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Forgotten entries per receiver (ascending index), each receiver's in insertion order:
    (receiver index, sender rank)."""
    receiver = gone_key // n
    by = np.lexsort((gone_order, receiver))
    return receiver[by], (gone_key % n)[by]


def row_view(a: np.ndarray) -> np.ndarray:
    """A 1-D view of ``a`` with one element per row: gathers and scatters of (M, 3) rows as
    one opaque 24-byte element each are several times quicker than numpy's 2-D indexing."""
    if a.ndim == 1:
        return a
    a = np.ascontiguousarray(a)
    return a.view(np.dtype((np.void, a.dtype.itemsize * a.shape[1]))).reshape(-1)
