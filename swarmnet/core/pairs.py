"""Close pairs of one loop's positions with a grid of cells (numpy, O(N log N + candidates)).

``close_pairs(positions, h)`` finds every unordered pair (i < j) of finite positions closer than
``h`` from the candidates of a grid of cells a hair larger than ``h`` (each cell paired with
itself and its 13 forward neighbours, so each candidate once), so a loop of N UAVs costs about
N times the neighbours within reach, never an N x N array. The pairs come in
``itertools.combinations`` order (i, then j), and their distances are computed with the very
operations of ``swarmnet.core.metrics.pair_distances`` (``norm(p[i] - p[j])``), so a metric
built from them equals, bit for bit, the same metric built from all pairs
(``tests/unit/test_pairs.py``: against every pair and against scipy's KD-tree, which this grid
replaced so that ``swarm sim`` never imports scipy for it).
"""

from __future__ import annotations

import functools

import numpy as np

SMALL_N = 48
"""Up to this many positions every pair is measured (about 1100 pairs): faster than the
grid (measured on a forest flock, h = 3 m: 40 UAVs 41 against 44 us, 100 UAVs 217 against
104, against scipy's KD-tree which the grid replaced)."""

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
    a, b = grid_candidates(positions[finite], h)
    if not len(a):
        return empty, empty, np.zeros(0)
    a, b = finite[a], finite[b]
    i, j = np.minimum(a, b), np.maximum(a, b)
    # Measured first, put in (i, j) order after: only the pairs within h are sorted.
    d = pair_distance(positions, i, j)
    kept = np.flatnonzero(d < h)
    i, j, d = i[kept], j[kept], d[kept]
    rank = np.argsort(i * len(positions) + j)  # the keys are unique: one order
    return i[rank], j[rank], d[rank]


_CELL_MARGIN = 1e-6
"""Cells are ``h * (1 + margin)``: a pair closer than ``h`` (as ``pair_distance`` rounds it)
is less than a cell apart on every axis even after the rounding of ``(x - low) / cell``
(relative 1e-16 of at most ``_MAX_CELLS``: 1e-8 of a cell)."""

_MAX_CELLS = 1e8
"""At most this many cells along an axis (larger cells past it: still every pair, more
candidates), so the cell coordinates stay exact to far below the margin."""


def grid_candidates(points: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(a, b): row pairs of finite (M, 3) ``points``, each unordered pair at most once and
    a != b, among them every pair less than ``h`` apart on each axis.

    Rows are binned into cells of side a hair over ``h`` and sorted by cell; a row is paired
    with the rows after it in its own cell and with every row of the 13 neighbour cells that
    come after its cell (x, then y, then z): ``(0, 0, +1)``, ``(0, +1, dz)`` and
    ``(+1, dy, dz)``. z is the fastest axis of the cell key and is padded, so the three cells
    of a (dx, dy) column are consecutive keys: one ``searchsorted`` range each, five in all.
    """
    low = points.min(axis=0)
    extent = float((points.max(axis=0) - low).max())
    cell = max(h * (1.0 + _CELL_MARGIN), extent / _MAX_CELLS)
    coords = np.floor((points - low) / cell).astype(np.int64)
    for axis in range(3):
        # Axes a few cells wide keep their coordinates; with more cells than fit a key,
        # empty stretches shrink to one empty cell (neighbours stay neighbours).
        if int(coords[:, axis].max()) >= 2_000_000:
            coords[:, axis] = _squeezed(coords[:, axis])
    coords += 1  # a padding cell on either side: no neighbour key wraps onto another cell
    span = coords.max(axis=0) + 2
    sy, sz = int(span[1]), int(span[2])
    keys = (coords[:, 0] * sy + coords[:, 1]) * sz + coords[:, 2]
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    m = len(points)
    here = np.arange(m, dtype=np.int64)
    column = sy * sz
    # (first key, last key) of each range, as offsets to a row's own key.
    ranges = ((sz - 1, sz + 1), (column - sz - 1, column - sz + 1),
              (column - 1, column + 1), (column + sz - 1, column + sz + 1))  # fmt: skip
    starts = [here + 1]  # the rows after it in its own cell and in the cell above (dz = +1)
    ends = [np.searchsorted(sorted_keys, sorted_keys + 1, "right")]
    for first, last in ranges:
        starts.append(np.searchsorted(sorted_keys, sorted_keys + first, "left"))
        ends.append(np.searchsorted(sorted_keys, sorted_keys + last, "right"))
    lo = np.concatenate(starts)
    count = np.concatenate(ends) - lo
    total = int(count.sum())
    if not total:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    owner = np.repeat(np.tile(here, len(starts)), count)
    # Row k of the expansion: lo of its range plus its place within the range.
    within = np.arange(total, dtype=np.int64) - np.repeat(np.cumsum(count) - count, count)
    other = np.repeat(lo, count) + within
    return order[owner], order[other]


def _squeezed(c: np.ndarray) -> np.ndarray:
    """Cell coordinates with every gap of two or more cells made two: the same coordinates
    for the rows that are neighbours (or share a cell), and at most 2M distinct ones."""
    values, inverse = np.unique(c, return_inverse=True)
    steps = np.minimum(np.diff(values), 2)
    squeezed = np.concatenate([np.zeros(1, np.int64), np.cumsum(steps)])
    return squeezed[inverse.reshape(-1)]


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
