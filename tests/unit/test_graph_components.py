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
