"""Every UAV's neighbours as rows of one array, and the sums over them taken in id order.

A batch of N UAVs with M neighbour entries in all keeps them as M rows grouped by UAV (UAV
0's first), each UAV's in ascending neighbour id: the order ``SwarmAgent.neighbours`` sorts
them in and the order the scalar step sums them in. Only heard pairs cost: a (K, N) slot
array with K the largest neighbour count would hold K * N entries, several times M when the
counts differ (a swarm's edge hears fewer than its middle).

``RowPlan.seq_sum`` adds each UAV's rows one after the other from ``0.0``, as the scalar
``+=`` loops do, vectorized across UAVs: the rows are put slot-major (slot k of every UAV
that has a k-th neighbour, UAVs by descending count, so the UAVs with a slot k are a prefix)
and slot k is added into that prefix of the running sums, one in-place addition per slot.
A sum started at ``+0.0`` is never ``-0.0``, so masked rows may add ``+0.0`` (``0.0 + x`` is
``x`` for every other ``x``) and no sum changes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class NeighbourRows:
    """M neighbour rows of N UAVs, grouped by UAV in index order, each UAV's in ascending id."""

    owner: np.ndarray
    """(M,) int64, non-decreasing: the UAV (row of the batch) whose neighbour this is."""
    ids: np.ndarray
    """(M,) int64: the neighbour's id."""
    offset: np.ndarray
    """(M, 3) float64: the neighbour's position minus mine, carried forward, m."""
    velocity: np.ndarray
    """(M, 3) float64: the neighbour's velocity, m/loop."""
    stalled: np.ndarray
    """(M,) bool: a straggler cohesion no longer waits for (``Neighbour.stalled``)."""
    n: int
    """N, the UAVs of the batch."""
    plan: RowPlan = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "plan", RowPlan(self.owner, self.n))

    @property
    def size(self) -> int:
        """N, the UAVs of the batch."""
        return self.n


class RowPlan:
    """How M rows grouped by owner (non-decreasing ``owner``) reduce to per-owner values."""

    __slots__ = ("_cum", "_gather", "_nonempty", "_order", "_prefix", "count", "n", "starts")

    def __init__(self, owner: np.ndarray, n: int) -> None:
        self.n = n
        self.count = np.bincount(owner, minlength=n) if len(owner) else np.zeros(n, np.int64)
        """(N,) rows per owner."""
        self.starts = np.zeros(n, np.int64)
        """(N,) each owner's first row."""
        if n > 1:
            np.cumsum(self.count[:-1], out=self.starts[1:])
        self._nonempty = self.count > 0
        k = int(self.count.max()) if n else 0
        self._prefix: list[int] = []
        self._order = self._gather = self._cum = np.zeros(0, np.int64)
        if k and self.count.min() != k:  # ragged: the slot-major order of the rows
            slot = np.arange(len(owner)) - self.starts[owner]
            self._order = np.argsort(-self.count, kind="stable")
            place = np.empty(n, np.int64)
            place[self._order] = np.arange(n)
            hist = np.bincount(self.count, minlength=k + 1)
            with_slot = n - np.cumsum(hist)[:k]  # owners with more than k rows, k = 0..K-1
            self._cum = np.zeros(k + 1, np.int64)
            np.cumsum(with_slot, out=self._cum[1:])
            # Row of each slot-major place (the inverse of each row's place).
            self._gather = np.empty(len(owner), np.int64)
            self._gather[self._cum[slot] + place[owner]] = np.arange(len(owner))
            self._prefix = with_slot.tolist()

    @property
    def width(self) -> int:
        """K, the largest row count of an owner."""
        return int(self.count.max()) if self.n else 0

    def seq_sum(self, parts: np.ndarray) -> np.ndarray:
        """(N, C) sums of the (M, C) ``parts`` per owner, row after row from ``0.0``.

        ``parts`` may be modified."""
        n, c = self.n, parts.shape[1]
        if not len(parts):
            return np.zeros((n, c))
        if not self._prefix:  # every owner has k rows: (N, k, C), summed along k
            k = len(parts) // n
            grid = parts.reshape(n, k, c)
            grid[:, 0] += 0.0  # the scalar sum's 0.0 + x: -0.0 becomes +0.0
            return np.add.accumulate(grid, axis=1)[:, -1]
        slot_major = parts.take(self._gather, axis=0)
        acc = np.zeros((n, c))
        cum = self._cum.tolist()
        for k, owners in enumerate(self._prefix):
            acc[:owners] += slot_major[cum[k] : cum[k + 1]]
        out = np.empty_like(acc)
        out[self._order] = acc
        return out

    def minimum(self, values: np.ndarray, initial: float) -> np.ndarray:
        """(N,) the smallest of each owner's ``values`` (M,) and ``initial`` (order-free)."""
        out = np.full(self.n, initial)
        if len(values):
            least = np.minimum.reduceat(values, self.starts[self._nonempty])
            out[self._nonempty] = np.where(least < initial, least, initial)
        return out

    def maximum(self, values: np.ndarray, floor: np.ndarray) -> np.ndarray:
        """(N,) ``np.maximum`` of ``floor`` (N,) and each owner's largest ``values`` (M,)."""
        if not len(values):
            return floor
        out = floor.copy()
        most = np.maximum.reduceat(values, self.starts[self._nonempty])
        out[self._nonempty] = np.maximum(floor[self._nonempty], most)
        return out
