"""``order``, ``components`` and ``connectivity`` of one loop from its reach edges (pure numpy).

``swarmnet.core.metrics`` defines the three on a dense (N, N) reach matrix; these are the same
definitions on an edge list (i < j), for swarms too large for N x N arrays and for
``eigvalsh``'s O(N^3) (about 6 s a loop at 1000 UAVs on this project's machine). The streaming
evaluator uses the dense forms up to ``swarmnet.evaluator.DENSE_LIMIT`` UAVs (so every world's
``metrics.json`` is what it always was) and these above. ``components`` is exact;
``order`` sums in another order (last bits); ``connectivity`` is lambda_2 by Lanczos iteration
to a Ritz residual of ``LANCZOS_TOL`` (``tests/unit/test_graph_metrics.py`` checks all
three against the dense forms).
"""

from __future__ import annotations

from typing import Any

import numpy as np

# scipy (sparse, csgraph, linalg) is imported in the functions that use it: a small swarm's
# run never does (its components below, its lambda_2 dense in core.metrics), and importing
# it costs `swarm sim` ~0.15 s of start-up.

LANCZOS_TOL = 1e-7
"""Lanczos stops when the Ritz residual of lambda_2 is below this times lambda_max's bound
(the eigenvalue's error is of the order of the residual squared over the spectral gap)."""

LANCZOS_MAX = 300
"""At most this many Lanczos vectors (each of N floats) are kept."""

_CHECK_EVERY = 8
"""Lanczos iterations between convergence checks (each an eigh of the tridiagonal matrix)."""

_MIN_SPEED = 1e-3  # as metrics._MIN_SPEED: slower UAVs have no direction to compare

SMALL_GRAPH = 64
"""Up to this many nodes ``components`` unites the edges in plain Python (no scipy import)."""

MID_GRAPH = 256
"""Up to this many nodes (the evaluator's dense limit) ``components`` hooks and jumps in numpy
(no scipy import: 0.14-0.18 s of a 100-UAV ``swarm sim``'s start-up); above, scipy's single
pass over the CSR rows (a few hook rounds over 100,000s of edges cost more)."""


def components(n: int, i: np.ndarray, j: np.ndarray) -> int:
    """Connected components of the graph on ``n`` nodes with edges ``(i[k], j[k])``."""
    if n == 0:
        return 0
    if n <= SMALL_GRAPH:
        return _components_small(n, i.tolist(), j.tolist())
    if n <= MID_GRAPH:
        return _components_hooked(n, np.asarray(i, np.int64), np.asarray(j, np.int64))
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    # scipy's union of the edges in one pass (exact; 8 ms a loop at 1000 UAVs as label
    # propagation in numpy, which needs as many sweeps as the graph is wide).
    if len(i) > 1 and not (i[1:] >= i[:-1]).all():
        graph = sp.csr_array((np.ones(len(i)), (i, j)), shape=(n, n))
    else:
        # Edges by ascending i (the evaluator's): the CSR rows as they come, no COO sort
        # (1.7 -> 1.2 ms at 127,000 edges).
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(i, minlength=n), out=indptr[1:])
        graph = sp.csr_array((np.ones(len(i)), j, indptr), shape=(n, n))
    count, _ = connected_components(graph, directed=False)
    return int(count)


def _components_small(n: int, i: list[int], j: list[int]) -> int:
    """``components`` by union-find (the same count: it is exact either way)."""
    root = list(range(n))

    def find(a: int) -> int:
        while root[a] != a:
            root[a] = root[root[a]]
            a = root[a]
        return a

    count = n
    for a, b in zip(i, j, strict=True):
        ra, rb = find(a), find(b)
        if ra != rb:
            root[ra] = rb
            count -= 1
    return count


def _components_hooked(n: int, i: np.ndarray, j: np.ndarray) -> int:
    """``components`` by hooking and pointer jumping (exact, a few numpy rounds).

    Every node points at a node of lower or equal index (its label); each round every root
    that an edge joins to another root is hooked under the least such root, then every
    label jumps to its root. Labels only ever point lower, so there are no cycles, and each
    round hooks at least one root while an edge joins two: the count of roots left is the
    count of components."""
    label = np.arange(n, dtype=np.int64)
    while True:
        a, b = label[i], label[j]
        apart = a != b
        if not apart.any():
            return int(np.count_nonzero(label == np.arange(n)))
        a, b = a[apart], b[apart]
        np.minimum.at(label, np.maximum(a, b), np.minimum(a, b))
        while True:
            jumped = label[label]
            if np.array_equal(jumped, label):
                break
            label = jumped


def order(velocities: np.ndarray, i: np.ndarray, j: np.ndarray) -> float | None:
    """``metrics.order`` of one loop: mean over UAVs of the mean cosine with its neighbours'."""
    n = len(velocities)
    speed = np.linalg.norm(velocities, axis=1)
    moving = speed > _MIN_SPEED
    unit = np.where(moving[:, None], velocities / np.maximum(speed, _MIN_SPEED)[:, None], 0.0)
    if moving.all():
        a, b = i, j
    else:
        both = moving[i] & moving[j]
        a, b = i[both], j[both]
    # sum(unit[a] * unit[b], axis=1) as column adds: numpy sums the three left to right, so
    # the same floats, from contiguous columns (5.9 -> 1.7 ms at 127,000 edges).
    ux, uy, uz = np.ascontiguousarray(unit.T)
    cos = (ux[a] * ux[b] + uy[a] * uy[b]) + uz[a] * uz[b]
    total = np.bincount(a, cos, n) + np.bincount(b, cos, n)
    count = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    has = count > 0
    return float(np.mean(total[has] / count[has])) if has.any() else None


def fiedler_value(
    n: int, i: np.ndarray, j: np.ndarray, start: np.ndarray | None = None
) -> tuple[float, np.ndarray | None]:
    """lambda_2 of the graph Laplacian of a connected graph, and its (approximate) vector.

    Lanczos with full reorthogonalisation on the complement of the constant vector (the
    eigenvector of lambda_1 = 0). ``start``, a previous loop's vector, makes a slowly
    changing swarm converge in a few iterations; without one the start is a fixed vector, so
    the result is deterministic.
    """
    if n < 2:
        return 0.0, None
    from scipy.linalg import eigh_tridiagonal

    degree = (np.bincount(i, minlength=n) + np.bincount(j, minlength=n)).astype(float)
    # The Laplacian as a sparse matrix, no N x N array: a BLAS product of (N, N) costs 11 ms at
    # 1000 UAVs on a loaded 2-core machine (OpenBLAS threads wait on each other), two
    # bincounts a product 0.5-1 ms at 27,000 edges, this CSR product 0.05-0.15 ms.
    laplacian = _laplacian(n, i, j, degree)

    ones = np.full(n, 1.0 / np.sqrt(n))
    v = np.cos(np.arange(n) * 2.399963229728653) if start is None else start.copy()
    v -= ones * (ones @ v)
    if not np.linalg.norm(v) > 0.0:
        v = np.cos(np.arange(n) * 2.399963229728653)
        v -= ones * (ones @ v)
    basis = np.zeros((min(LANCZOS_MAX, n - 1), n))
    basis[0] = v / np.linalg.norm(v)
    alpha: list[float] = []
    beta: list[float] = []
    scale = 2.0 * float(degree.max()) if n else 1.0  # >= lambda_max
    theta, y = 0.0, np.ones(1)
    for k in range(len(basis)):
        w = laplacian @ basis[k]
        alpha.append(float(w @ basis[k]))
        for _ in range(2):  # twice is enough (Kahan): keeps the basis orthogonal in floats
            w -= basis[: k + 1].T @ (basis[: k + 1] @ w)
            w -= ones * (ones @ w)
        b = float(np.linalg.norm(w))
        last = k + 1 == len(basis) or b <= LANCZOS_TOL * scale
        if k % _CHECK_EVERY == _CHECK_EVERY - 1 or last:
            # Only the smallest eigenpair of the tridiagonal matrix, in O(k) (a dense eigh
            # of it took 6 ms a check at k ~ 40 on the loaded machine).
            values, vectors = eigh_tridiagonal(
                np.array(alpha), np.array(beta), select="i", select_range=(0, 0)
            )
            theta, y = float(values[0]), vectors[:, 0]
            if last or b * abs(y[-1]) <= LANCZOS_TOL * scale:
                break
        beta.append(b)
        basis[k + 1] = w / b
    vector = basis[: len(y)].T @ y
    return theta, vector


def _laplacian(n: int, i: np.ndarray, j: np.ndarray, degree: np.ndarray) -> Any:
    """The graph Laplacian as the canonical CSR (each row's columns ascending) scipy makes
    from its COO entries: the same arrays (so the same products, bit for bit), without
    scipy's COO conversion and index sort (19 -> 6 ms at 230,000 edges). Edges must be
    distinct pairs i != j (scipy would sum a repeated one)."""
    import scipy.sparse as sp

    if n <= _DENSE_BUILD_MAX_N and n * n <= _DENSE_BUILD_FILL * (2 * len(i) + n):
        return _laplacian_dense(n, i, j, degree)
    key = i * n + j
    if len(i) > 1 and not (key[1:] > key[:-1]).all():
        order = np.argsort(key, kind="stable")  # the evaluator's edges come sorted
        i, j = i[order], j[order]
    # Each row r holds, columns ascending: the edges (k, r) with k < r (ascending k, as the
    # sorted edges list them), the diagonal, the edges (r, k) with k > r: a stable sort of
    # that sequence by row alone (a radix sort on 16-bit rows) puts every entry in place.
    rows = np.concatenate([j, np.arange(n), i])
    cols = np.concatenate([i, np.arange(n), j])
    small = rows.astype(np.uint16) if n <= 1 << 16 else rows
    order = np.argsort(small, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    data = np.concatenate([np.full(len(i), -1.0), degree, np.full(len(i), -1.0)])[order]
    return sp.csr_array((data, cols[order], indptr), shape=(n, n))


_DENSE_BUILD_MAX_N = 4096
"""Up to this many nodes (a 16 MB boolean matrix) a well-filled Laplacian is built through
an (N, N) mask (``_laplacian_dense``)."""

_DENSE_BUILD_FILL = 3
"""... when the mask's N^2 cells are at most this many times its entries (2 E + N): scanning
them then costs less than the sort (1000 UAVs of the gathered 60 s run, best of 5 on the
shared machine: 495,721 edges 25.7 -> 14.1 ms; 184,209: 7.4 -> 5.9 ms; 138,604 the same
5.6 ms; 72,176: 2.4 against 4.3 ms, so the sort)."""


def _laplacian_dense(n: int, i: np.ndarray, j: np.ndarray, degree: np.ndarray) -> Any:
    """``_laplacian``'s arrays through an (N, N) mask: its row-major nonzeros are the
    canonical CSR's entries in place (each row's columns ascending, the diagonal among
    them), in any edge order; no sort. The diagonal of row r comes after its lower
    neighbours (the edges (k, r), counted by ``bincount(j)``)."""
    import scipy.sparse as sp

    mask = np.zeros((n, n), dtype=bool)
    mask[i, j] = True
    mask[j, i] = True
    mask.flat[:: n + 1] = True
    # Its own contiguous array: a strided view of nonzero's result would be copied by
    # every product (2.1 against 0.8 ms a product).
    cols = np.ascontiguousarray(np.nonzero(mask)[1])
    lower = np.bincount(j, minlength=n)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(lower + np.bincount(i, minlength=n) + 1, out=indptr[1:])
    data = np.full(len(cols), -1.0)
    data[indptr[:-1] + lower] = degree
    return sp.csr_array((data, cols, indptr), shape=(n, n))


def connectivity(
    n: int,
    i: np.ndarray,
    j: np.ndarray,
    start: np.ndarray | None = None,
    parts: int | None = None,
) -> tuple[float, np.ndarray | None]:
    """``metrics.connectivity`` (lambda_2 / N, 0 when disconnected) and the Fiedler vector.

    ``parts``: the graph's components if already known.
    """
    if parts is None:
        parts = components(n, i, j) if n >= 2 else 1
    if n < 2 or parts > 1:
        return 0.0, None
    value, vector = fiedler_value(n, i, j, start)
    return max(value, 0.0) / n, vector
