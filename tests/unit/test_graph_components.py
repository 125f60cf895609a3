"""``graph_metrics.components`` of a small graph (plain union-find, no scipy) is scipy's."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from swarmnet.core import graph_metrics as g


def test_small_graphs_count_the_components_scipy_counts() -> None:
    rng = np.random.default_rng(3)
    checked = 0
    for n in range(1, g.SMALL_GRAPH + 1):
        for density in (0.0, 0.5 / n, 2.0 / n, 0.3):
            ii, jj = np.triu_indices(n, 1)
            keep = rng.random(len(ii)) < density
            i, j = ii[keep], jj[keep]
            graph = sp.csr_array((np.ones(len(i)), (i, j)), shape=(n, n))
            want, _ = connected_components(graph, directed=False)
            assert g.components(n, i, j) == want
            checked += want > 1
    assert checked > 50  # most graphs split: the count is tested, not only "1"
    assert g.components(0, np.zeros(0, int), np.zeros(0, int)) == 0


def test_mid_graphs_hooked_in_numpy_count_the_components_scipy_counts() -> None:
    """Above ``SMALL_GRAPH`` up to ``MID_GRAPH`` nodes (numpy's hooking, no scipy): random
    graphs of every density, and paths and stars in shuffled order (the most rounds)."""
    rng = np.random.default_rng(4)
    checked = 0
    for n in (g.SMALL_GRAPH + 1, 80, 100, 150, 200, g.MID_GRAPH):
        for density in (0.0, 0.5 / n, 1.0 / n, 2.0 / n, 0.05, 0.5):
            ii, jj = np.triu_indices(n, 1)
            keep = rng.random(len(ii)) < density
            i, j = ii[keep], jj[keep]
            graph = sp.csr_array((np.ones(len(i)), (i, j)), shape=(n, n))
            want, _ = connected_components(graph, directed=False)
            assert g.components(n, i, j) == want
            checked += want > 1
        perm = rng.permutation(n)
        path_i, path_j = perm[:-1], perm[1:]
        cut = rng.random(n - 1) < 0.1  # a path broken in places
        for a, b in (
            (path_i, path_j),
            (path_i[~cut], path_j[~cut]),
            (np.full(n - 1, perm[0]), perm[1:]),
        ):
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            graph = sp.csr_array((np.ones(len(lo)), (lo, hi)), shape=(n, n))
            want, _ = connected_components(graph, directed=False)
            assert g.components(n, lo, hi) == want
    assert checked > 20
