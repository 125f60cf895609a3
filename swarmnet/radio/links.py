"""Per directed link state of the radio channel as square arrays (pure).

UAV ids are mapped to dense indices in the order they are first seen; row = sender, column =
receiver. Arrays grow by doubling, so a scalar call and a vectorized tick index the same state:
the link's packet count (the counter of its random draws, ``swarmnet.radio.draws``), its
Gilbert-Elliott state (``-1`` before the first packet) and its last delivery time (FIFO).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from swarmnet.radio import draws


class LinkState:
    """Packet counts, burst states, FIFO times and draw keys of every directed link."""

    def __init__(self, seed: int) -> None:
        self.seed_64 = draws.seed_key(seed)
        self.index: dict[int, int] = {}
        self.ids: list[int] = []
        self.count = np.zeros((0, 0), np.int64)
        self.bad = np.zeros((0, 0), np.int8)
        self.last_at = np.zeros((0, 0), np.float64)
        self.key = np.zeros((0, 0), np.uint64)

    def of(self, uav: int) -> int:
        """Dense index of ``uav`` (added on first sight)."""
        i = self.index.get(uav)
        if i is None:
            self.add([uav])
            i = self.index[uav]
        return i

    def indices(self, uavs: Iterable[int]) -> np.ndarray:
        """Dense indices of many UAVs, adding the unseen ones (in the order given)."""
        uavs = list(uavs)
        new = [u for u in dict.fromkeys(uavs) if u not in self.index]
        if new:
            self.add(new)
        index = self.index
        return np.fromiter((index[u] for u in uavs), np.int64, len(uavs))

    def add(self, uavs: list[int]) -> None:
        """Give each UAV of ``uavs`` (none seen before) the next dense index, growing the link
        arrays and keying its new links."""
        old = len(self.ids)
        for uav in uavs:
            self.index[uav] = len(self.ids)
            self.ids.append(uav)
        n = len(self.ids)
        size = self.count.shape[0]
        if n > size:
            size = max(n, 2 * size, 8)
            self.count = _grown(self.count, size, 0)
            self.bad = _grown(self.bad, size, -1)
            self.last_at = _grown(self.last_at, size, -math.inf)
            self.key = _grown(self.key, size, 0)
        ids = np.asarray(self.ids, np.int64)
        # Keys of every link touching a new UAV: its row and its column.
        self.key[old:n, :n] = draws.link_key_array(self.seed_64, ids[old:n, None], ids[None, :])
        self.key[:n, old:n] = draws.link_key_array(self.seed_64, ids[:, None], ids[None, old:n])


def _grown(a: np.ndarray, size: int, fill: float) -> np.ndarray:
    out = np.full((size, size), fill, a.dtype)
    out[: a.shape[0], : a.shape[1]] = a
    return out


class LinkCounts:
    """Per directed link counters of a relay, (n, n, K) int64 over ``LinkState``'s indices."""

    def __init__(self, state: LinkState, keys: int) -> None:
        self.state = state
        self.counts = np.zeros((0, 0, keys), np.int64)

    def add(self, li: np.ndarray, lj: np.ndarray, rows: np.ndarray) -> None:
        """Add ``rows`` (F, R, K) to the links ``(li[f], lj[r])`` (each link at most once)."""
        size = self.state.count.shape[0]
        if self.counts.shape[0] < size:
            grown = np.zeros((size, size, self.counts.shape[2]), np.int64)
            n = self.counts.shape[0]
            grown[:n, :n] = self.counts
            self.counts = grown
        at = np.ix_(li, lj)
        self.counts[at] += rows

    def as_dict(self) -> dict[tuple[int, int], list[int]]:
        """``{(sender, receiver): counts}`` of every link with at least one call."""
        ids = self.state.ids
        n = len(ids)
        counts = self.counts[:n, :n]
        out = {}
        for i, j in zip(*np.nonzero(counts[:, :, 0]), strict=True):
            out[(ids[i], ids[j])] = counts[i, j].tolist()
        return out
