"""Close pairs of one loop's positions with a KD-tree (scipy, O(N log N + N * neighbours)).

``close_pairs(positions, h)`` finds every unordered pair (i < j) of finite positions closer than
``h`` from the candidates of a KD-tree (``scipy.spatial.cKDTree.query_pairs``), so a loop of N
UAVs costs about N times the neighbours within reach, never an N x N array. The pairs come in
``itertools.combinations`` order (i, then j), and their distances are computed with the very
operations of ``swarmnet.core.metrics.pair_distances`` (``norm(p[i] - p[j])``), so a metric
built from them equals, bit for bit, the same metric built from all pairs
(``tests/unit/test_pairs.py``).
"""

from __future__ import annotations

import functools

import numpy as np

SMALL_N = 48
"""Up to this many positions every pair is measured (about 1100 pairs): faster than the
KD-tree (measured on a forest flock, h = 3 m: 40 UAVs 41 against 44 us, 100 UAVs 217 against
104)."""

_BLOCK = 512
"""Rows per block of the all-pairs fallback (bounds its (block, N, 3) temporary)."""

_COLUMNS_FROM = 1024
"""From this many pairs ``pair_distance`` gathers column by column (fewer array steps below)."""


@functools.lru_cache(maxsize=8)
def all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Every pair i < j of ``n`` rows, i then j ascending (``triu_indices``), kept per ``n``."""
    i, j = np.triu_indices(n, k=1)
    return i.astype(np.int64), j.astype(np.int64)


def pair_distance(positions: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Distances of pairs ``(i[k], j[k])`` exactly as ``metrics.pair_distances`` computes them.

    ``norm(axis=1)`` of three columns sums their squares left to right, ``(x*x + y*y) + z*z``;
    written as column adds it is the same floats (``tests/unit/test_evaluator.py``) at a
    quarter of the time (numpy's reduction over a length-3 axis runs a loop per row).
    """
    if len(i) < _COLUMNS_FROM:
        delta = positions[i] - positions[j]
        sq = delta * delta
        return np.sqrt((sq[:, 0] + sq[:, 1]) + sq[:, 2])
    # Many pairs: gathers from each coordinate's own column (contiguous) and the same
    # operations per pair, so the same floats (3.1 -> 1.1 ms at 127,000 pairs).
    x, y, z = np.ascontiguousarray(positions.T)
    dx, dy, dz = x[i] - x[j], y[i] - y[j], z[i] - z[j]
    return np.sqrt((dx * dx + dy * dy) + dz * dz)


def close_pairs(positions: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(i, j, d): pairs i < j of (N, 3) ``positions`` with distance ``d < h``, in (i, j) order.

    Rows holding a NaN (a UAV without a sample) take part in no pair.
    """
    if not h > 0.0:
        raise ValueError(f"h must be > 0, got {h!r}")
    n = len(positions)
    if n <= SMALL_N:
        # A few UAVs: every pair at once is cheaper than the grid (and gives the same pairs).
        i, j = all_pairs(n)
        d = pair_distance(positions, i, j)
        near = d < h  # NaN compares False
        return i[near], j[near], d[near]
    finite = np.flatnonzero(np.isfinite(positions).all(axis=1))
    empty = np.zeros(0, dtype=np.int64)
    if finite.size < 2:
        return empty, empty, np.zeros(0)
    # Imported here: scipy.spatial costs 0.1-0.3 s of start-up that a small swarm never needs.
    from scipy.spatial import cKDTree

    # The candidates from scipy's KD-tree (its own distances, so a radius a hair longer than
    # h: no pair within h is missed), then measured and kept as above (4-5x quicker than a
    # numpy grid of 27 cells at 1000 UAVs: 0.5-1.2 against 2.6-4.9 ms for h = 3 m).
    pairs = cKDTree(positions[finite]).query_pairs(h * (1.0 + 1e-9) + 1e-12, output_type="ndarray")
    if not len(pairs):
        return empty, empty, np.zeros(0)
    i, j = finite[pairs[:, 0]], finite[pairs[:, 1]]
    # Measured first, put in (i, j) order after: only the pairs within h are sorted.
    d = pair_distance(positions, i, j)
    kept = np.flatnonzero(d < h)
    i, j, d = i[kept], j[kept], d[kept]
    rank = np.argsort(i * len(positions) + j)  # the keys are unique: one order
    return i[rank], j[rank], d[rank]


def min_pair_distance(positions: np.ndarray, h: float) -> float:
    """The smallest distance between two finite rows of ``positions`` (NaN if fewer than two).

    Pairs closer than ``h`` are found by ``close_pairs``; when there are none ``h`` grows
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
