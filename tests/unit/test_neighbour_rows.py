"""``RowPlan``'s per-UAV sums are the scalar ``+=`` loops' sums, bit for bit, in any layout."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from swarmnet.core.neighbour_rows import RowPlan


def scalar_sums(owner: np.ndarray, parts: np.ndarray, n: int) -> list[list[float]]:
    """Row after row from 0.0, per owner, as ``flocking`` sums its neighbours."""
    sums = [[0.0] * parts.shape[1] for _ in range(n)]
    for o, row in zip(owner.tolist(), parts.tolist(), strict=True):
        for c, x in enumerate(row):
            sums[o][c] += x
    return sums


def bits(a: np.ndarray | list[list[float]]) -> bytes:
    flat = np.asarray(a, dtype=float).ravel().tolist()
    return struct.pack(f"{len(flat)}d", *flat)


@pytest.mark.parametrize("layout", ["ragged", "uniform", "some empty", "none"])
def test_seq_sum_is_the_sequential_sum(layout: str) -> None:
    rng = np.random.default_rng(7)
    n = 40
    if layout == "ragged":
        counts = rng.integers(1, 30, n)
    elif layout == "uniform":
        counts = np.full(n, 12)
    elif layout == "some empty":
        counts = rng.integers(0, 5, n)
    else:
        counts = np.zeros(n, np.int64)
    owner = np.repeat(np.arange(n), counts)
    # Magnitudes far apart, so the order of the additions shows in the last bits; -0.0 too.
    parts = rng.standard_normal((len(owner), 5)) * 10.0 ** rng.integers(-8, 8, (len(owner), 5))
    parts[rng.random(parts.shape) < 0.1] = -0.0
    plan = RowPlan(owner, n)
    got = plan.seq_sum(parts.copy())
    assert bits(got) == bits(scalar_sums(owner, parts, n))
    # np.sum's pairwise order differs: the test can tell the orders apart.
    if layout == "ragged":
        pairwise = np.zeros((n, 5))
        np.add.at(pairwise, owner, parts)
        reduce = np.add.reduceat(parts, plan.starts, axis=0)
        assert bits(reduce) != bits(got) or bits(pairwise) != bits(got)


def test_minimum_and_maximum_per_owner() -> None:
    owner = np.array([0, 0, 2, 2, 2, 3])
    values = np.array([0.5, 0.2, 0.9, 1.5, 0.7, 2.0])
    plan = RowPlan(owner, 5)
    assert plan.minimum(values, 1.0).tolist() == [0.2, 1.0, 0.7, 1.0, 1.0]
    floor = np.array([0.3, 0.1, 2.0, 0.0, 4.0])
    assert plan.maximum(values, floor).tolist() == [0.5, 0.1, 2.0, 2.0, 4.0]
