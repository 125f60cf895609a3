"""``swarmnet.core.exact``: ``math.dist`` over arrays, the same float as CPython's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmnet.core.exact import dist_to, norm3


@pytest.mark.parametrize("scale", [1e-3, 1.0, 37.0, 1e5, 1e-200, 1e200])
def test_equals_math_dist_to_the_bit(scale: float) -> None:
    rng = np.random.default_rng(round(math.log10(scale)) + 300)
    points = rng.normal(size=(20_000, 3)) * scale
    q = tuple((rng.normal(size=3) * scale).tolist())
    got = dist_to(points, (q[0], q[1], q[2]))
    want = np.array([math.dist(p, q) for p in points.tolist()])
    assert (got == want).all()
    # The naive formula differs in the last bit often: this test can tell the two apart.
    if 1e-100 < scale < 1e100:
        naive = np.sqrt(((points - np.asarray(q)) ** 2).sum(axis=1))
        assert (naive != want).any()


def test_edge_cases_are_math_hypot() -> None:
    rows = [[0.0, 0.0, 0.0], [-0.0, 3.0, 4.0], [math.inf, 0.0, 1.0], [math.nan, 1.0, 1.0],
            [-math.inf, math.nan, 0.0], [5e-324, 0.0, 0.0], [1e-310, 1e-310, 2e-310]]  # fmt: skip
    got = norm3(np.array(rows))
    want = [math.hypot(*r) for r in rows]
    for g, w in zip(got.tolist(), want, strict=True):
        assert g == w or (math.isnan(g) and math.isnan(w))
    assert norm3(np.zeros((0, 3))).shape == (0,)
