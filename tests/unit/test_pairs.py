"""``core.pairs.close_pairs``'s grid gives every pair closer than h, in (i, j) order, bit for bit.

Held against every pair (``metrics.pair_distances``, the definition) and, while scipy is
installed, against the KD-tree the grid replaced, over random, clustered, planar, lattice,
coincident, diverged and NaN point sets, and over hypothesis's.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from swarmnet.core import metrics as m
from swarmnet.core.pairs import SMALL_N, close_pairs, grid_candidates, pair_distance


def every_pair(p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The definition: every pair i < j (combinations order) with its distance below h."""
    dense = m.pair_distances(p[None])[0]
    ii, jj = np.triu_indices(len(p), 1)
    want = np.isfinite(dense) & (dense < h)
    return ii[want], jj[want], dense[want]


def kd_tree_pairs(p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What ``close_pairs`` computed with scipy's KD-tree before the grid."""
    spatial = pytest.importorskip("scipy.spatial")
    finite = np.flatnonzero(np.isfinite(p).all(axis=1))
    if finite.size < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    tree = spatial.cKDTree(p[finite])
    pairs = tree.query_pairs(h * (1.0 + 1e-9) + 1e-12, output_type="ndarray")
    i, j = finite[pairs[:, 0]], finite[pairs[:, 1]]
    d = pair_distance(p, i, j)
    kept = d < h
    i, j, d = i[kept], j[kept], d[kept]
    rank = np.argsort(i * len(p) + j)
    return i[rank], j[rank], d[rank]


def assert_same(got: tuple[np.ndarray, ...], want: tuple[np.ndarray, ...]) -> None:
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert got[2].tobytes() == want[2].tobytes()  # the same floats, bit for bit


def point_sets() -> list[tuple[str, np.ndarray, float]]:
    """Named (points, h) cases: random and degenerate."""
    rng = np.random.default_rng(14)
    cases: list[tuple[str, np.ndarray, float]] = []
    for n in (SMALL_N + 1, 100, 300, 1000):
        for h in (0.7, 3.0, 25.0):
            cases.append((f"uniform {n} h={h}", rng.uniform(-30, 30, (n, 3)), h))
    flock = rng.normal(0, 4, (400, 3))
    cases.append(("a tight flock", flock, 3.0))
    cases.append(("clustered", np.repeat(rng.uniform(0, 50, (20, 3)), 10, axis=0)
                  + rng.normal(0, 0.3, (200, 3)), 1.0))  # fmt: skip
    planar = rng.uniform(0, 40, (300, 3))
    planar[:, 2] = 5.0
    cases.append(("planar", planar, 2.0))
    line = np.zeros((200, 3))
    line[:, 0] = np.arange(200) * 0.5
    cases.append(("a line, spacing h/2", line, 1.0))
    lattice = np.stack(np.meshgrid(*[np.arange(6.0)] * 3), -1).reshape(-1, 3)
    cases.append(("a lattice, spacing exactly h", lattice, 1.0))  # none: d < h is strict
    cases.append(("a lattice, h a hair over", lattice, np.nextafter(1.0, 2.0)))
    cases.append(("a lattice, h = diagonal", lattice, float(np.sqrt(3.0))))
    coincident = rng.uniform(0, 10, (120, 3))
    coincident[::3] = coincident[0]
    cases.append(("coincident", coincident, 0.5))
    gaps = rng.uniform(-5, 5, (200, 3))
    gaps[::10] += 1e6  # a second swarm a thousand km off
    gaps[-1] = (1e9, -1e9, 3e8)  # a diverged UAV
    cases.append(("far apart and diverged", gaps, 2.0))
    holes = rng.uniform(0, 20, (150, 3))
    holes[rng.random(150) < 0.2] = np.nan
    holes[5, 1] = np.inf
    cases.append(("NaN and inf rows", holes, 4.0))
    cases.append(("all NaN but one", np.vstack([np.full((60, 3), np.nan), [[0, 0, 0]]]), 1.0))
    cases.append(("tiny h", rng.uniform(0, 1e-3, (200, 3)), 1e-5))
    cases.append(("huge h", rng.uniform(-100, 100, (120, 3)), 1e6))
    cases.append(("negative coordinates on cell edges", -np.repeat(lattice, 2, axis=0), 1.0))
    return cases


CASES = point_sets()


@pytest.mark.parametrize(("name", "points", "h"), CASES, ids=[c[0] for c in CASES])
def test_close_pairs_are_every_pair_and_the_kd_tree_s(
    name: str, points: np.ndarray, h: float
) -> None:
    got = close_pairs(points, h)
    assert_same(got, every_pair(points, h))
    assert_same(got, kd_tree_pairs(points, h))


def test_a_lattice_at_exactly_h_has_no_pair_but_a_hair_over_has_every_edge() -> None:
    lattice = np.stack(np.meshgrid(*[np.arange(6.0)] * 3), -1).reshape(-1, 3)
    assert close_pairs(lattice, 1.0)[0].size == 0
    assert close_pairs(lattice, np.nextafter(1.0, 2.0))[0].size == 3 * 5 * 36


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rows_a_hair_under_h_apart_are_pairs_wherever_they_fall_on_the_cells(axis: int) -> None:
    """20,000 rows on a line, each a hair under h from the next: its pair falls across every
    phase of the cells (a grid of cells 0.01 % smaller than h misses some). The
    spacing has few binary digits, so every coordinate and difference is exact."""
    h = 0.75
    line = np.zeros((20_000, 3))
    line[:, axis] = np.arange(len(line)) * (h - 2.0**-20)
    line[:, (axis + 1) % 3] = 3.0
    i, j, d = close_pairs(line, h)
    assert np.array_equal(i, np.arange(len(line) - 1)) and np.array_equal(j, i + 1)
    assert (d < h).all()


def test_the_grid_gives_each_pair_once_and_never_a_row_with_itself() -> None:
    rng = np.random.default_rng(2)
    p = rng.uniform(0, 10, (500, 3))
    a, b = grid_candidates(p, 1.5)
    assert not (a == b).any()
    keys = np.minimum(a, b) * len(p) + np.maximum(a, b)
    assert len(np.unique(keys)) == len(keys)


finite_points = arrays(
    np.float64,
    st.tuples(st.integers(SMALL_N + 1, 140), st.just(3)),
    elements=st.floats(-50, 50, allow_nan=False, width=64),
)


@settings(max_examples=60, deadline=None)
@given(points=finite_points, h=st.floats(1e-3, 60.0), snap=st.sampled_from([0.0, 0.5, 1.0]))
def test_close_pairs_equal_every_pair_on_any_points(
    points: np.ndarray, h: float, snap: float
) -> None:
    if snap:
        points = np.round(points / snap) * snap  # many rows on cell edges and coincident
    assert_same(close_pairs(points, h), every_pair(points, h))
