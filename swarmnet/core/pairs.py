"""Close pairs of one loop's positions with a uniform grid (pure numpy, O(N * neighbours)).

``close_pairs(positions, h)`` finds every unordered pair (i < j) of finite positions closer than
``h`` by looking only into the 27 grid cells of side ``h`` around each point, so a loop of N
UAVs costs N times the neighbours within reach, never an N x N array. The pairs come in
``itertools.combinations`` order (i, then j), and their distances are computed with the very
operations of ``swarmnet.core.metrics.pair_distances`` (``norm(p[i] - p[j])``), so a metric
built from them equals, bit for bit, the same metric built from all pairs
(``tests/unit/test_pairs.py``).
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

_OFFSETS = np.array(list(itertools.product((-1, 0, 1), repeat=3))[13:], dtype=np.int64)
"""A point's own cell and the 13 of its 26 neighbours that come after it: each pair of
neighbouring cells is visited from one side only."""

_MAX_CELLS = 1 << 20
"""Cells per axis the integer cell key can hold; a wider spread (a diverged UAV) is searched
with a coarser grid, which finds the same pairs with more candidates."""

SMALL_N = 128
"""Up to this many positions every pair is measured (about 8100 pairs): faster than the grid
(measured on a forest flock's positions, h = 3 m: 100 UAVs 198 us against the grid's 470, 150
about even, 200 1142 against 805)."""

_BLOCK = 512
"""Rows per block of the all-pairs fallback (bounds its (block, N, 3) temporary)."""


@functools.lru_cache(maxsize=8)
def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.int64), j.astype(np.int64)


def pair_distance(positions: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Distances of pairs ``(i[k], j[k])`` exactly as ``metrics.pair_distances`` computes them."""
    return np.linalg.norm(positions[i] - positions[j], axis=1)


def close_pairs(positions: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i, j, d): pairs i < j of (N, 3) ``positions`` with distance ``d < h``, in (i, j) order.

    Rows holding a NaN (a UAV without a sample) take part in no pair.
    """
    if not h > 0.0:
        raise ValueError(f"h must be > 0, got {h!r}")
    n = len(positions)
    if n <= SMALL_N:
        # A few UAVs: every pair at once is cheaper than the grid (and gives the same pairs).
        i, j = _all_pairs(n)
        d = pair_distance(positions, i, j)
        near = d < h  # NaN compares False
        return i[near], j[near], d[near]
    finite = np.flatnonzero(np.isfinite(positions).all(axis=1))
    empty = np.zeros(0, dtype=np.int64)
    if finite.size < 2:
        return empty, empty, np.zeros(0)
    p = positions[finite]
    lo = p.min(axis=0)
    cell_m = max(h, float((p.max(axis=0) - lo).max()) / (_MAX_CELLS - 4))
    cells = np.floor((p - lo) / cell_m).astype(np.int64) + 1  # >= 1: neighbours stay >= 0
    span = cells.max(axis=0) + 2
    key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    a_parts, b_parts = [], []
    for off in _OFFSETS:
        want = key + (off[0] * span[1] + off[1]) * span[2] + off[2]
        start = np.searchsorted(sorted_key, want, side="left")
        stop = np.searchsorted(sorted_key, want, side="right")
        counts = stop - start
        if not counts.any():
            continue
        # Point a's candidates are order[start[a]:stop[a]], laid end to end for every a.
        a = np.repeat(np.arange(len(p)), counts)
        shift = np.repeat(np.cumsum(counts) - counts - start, counts)
        b = order[np.arange(len(a)) - shift]
        if not off.any():  # the own cell: each pair once, not with itself
            keep = a < b
            a, b = a[keep], b[keep]
        a_parts.append(a)
        b_parts.append(b)
    if not a_parts:
        return empty, empty, np.zeros(0)
    a, b = np.concatenate(a_parts), np.concatenate(b_parts)
    i = finite[np.minimum(a, b)]
    j = finite[np.maximum(a, b)]
    # Measured first, put in (i, j) order after: only the pairs within h are sorted (the
    # candidates of 27 cells are several times more). Keys are unique: the same order.
    d = pair_distance(positions, i, j)
    kept = np.flatnonzero(d < h)
    i, j, d = i[kept], j[kept], d[kept]
    rank = np.argsort(i * len(positions) + j, kind="stable")
    return i[rank], j[rank], d[rank]


def min_pair_distance(positions: np.ndarray, h: float) -> float:
    """The smallest distance between two finite rows of ``positions`` (NaN if fewer than two).

    Pairs closer than ``h`` are found with the grid; when there are none the grid grows
    fourfold until it finds some, and an all-pairs pass in row blocks settles the rest. The
    value is one of the distances ``pair_distance`` gives, so it equals the minimum of
    ``metrics.pair_distances`` exactly.
    """
    finite = np.flatnonzero(np.isfinite(positions).all(axis=1))
    if finite.size < 2:
        return float("nan")
    p = positions[finite]
    extent = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
    while h <= extent:
        _, _, d = close_pairs(p, h)
        if d.size:
            return float(d.min())
        h *= 4.0
    best = float("inf")
    for a in range(0, len(p) - 1, _BLOCK):
        rows = np.arange(a, min(a + _BLOCK, len(p) - 1))
        i = np.repeat(rows, len(p) - 1 - rows)
        j = np.concatenate([np.arange(r + 1, len(p)) for r in rows])
        best = min(best, float(pair_distance(p, i, j).min()))
    return best
