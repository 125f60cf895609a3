"""The candidate links of a swarm that moves a little each loop, kept between loops (pure).

``radio.batch.grid_pairs`` finds the pairs in the 27 cells of side ``range_m`` around each
UAV: about six times the pairs within range, and a grid rebuilt every loop. ``NearPairs``
keeps a *Verlet list* instead: every pair within ``range_m + skin`` when it was built, reused
for as long as no UAV has moved more than ``skin / 2`` since then (each UAV's displacement is
checked every call). A pair within ``range_m`` now was within ``range_m + skin`` then, so the
list holds every pair in range; the caller measures the candidates and keeps those in range,
as it does with the grid's, so the outcome is the same pairs (``tests/unit/test_near_pairs.py``
checks them against ``grid_pairs`` over a random walk). The list is sorted receiver-major
(receiver, then sender), the order the simulator's radio hands deliveries over in, and never
holds a UAV's pair with itself.

The list is built again when ``range_m`` changes, when a position is not finite (a NaN
displacement fails the check) or when the positions change shape.
"""

from __future__ import annotations

import numpy as np

from swarmnet.radio.batch import grid_pairs

SKIN_FRACTION = 0.1
"""The skin as a share of the range: at a 20 m range and 0.2 m a loop, a list lasts >= 5
loops and holds (22/20)^3 = 1.3 times the pairs in range (the grid's 27 cells: ~6.4)."""

_MARGIN = 1e-9
"""Relative slack against rounding in the build's distances and the displacement check."""


class NearPairs:
    """Every (sender, receiver) pair of one set of positions that may be within a range."""

    def __init__(self, skin_fraction: float = SKIN_FRACTION) -> None:
        self._skin_fraction = skin_fraction
        self._built_at: np.ndarray | None = None
        self._range = float("nan")
        self._half_skin2 = 0.0
        self.sender = np.zeros(0, np.int64)
        """(P,) sender index of each candidate (rows of the positions)."""
        self.receiver = np.zeros(0, np.int64)
        """(P,) receiver index of each candidate."""
        self.builds = 0
        """How often the list was built (for tests and benchmarks)."""

    def pairs(self, positions: np.ndarray, range_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(sender, receiver) index pairs, sorted by (receiver, sender), without i == i: every
        pair of rows of ``positions`` (N, 3) within ``range_m`` is among them."""
        if not self._valid(positions, range_m):
            self._build(positions, range_m)
        return self.sender, self.receiver

    def _valid(self, positions: np.ndarray, range_m: float) -> bool:
        built = self._built_at
        if built is None or built.shape != positions.shape or range_m != self._range:
            return False
        moved = positions - built
        moved *= moved
        d2 = moved[:, 0] + moved[:, 1] + moved[:, 2]
        # NaN (a position not finite now or at the build) fails the comparison: rebuilt.
        return bool((d2 <= self._half_skin2).all())

    def _build(self, positions: np.ndarray, range_m: float) -> None:
        skin = self._skin_fraction * range_m
        reach = range_m + skin
        fi, rj = grid_pairs(positions, positions, reach)
        d = np.zeros(len(fi))
        for axis in range(3):
            column = np.ascontiguousarray(positions[:, axis])
            dx = column.take(fi) - column.take(rj)
            d += dx * dx
        keep = (d <= (reach * (1.0 + _MARGIN)) ** 2) & (fi != rj)
        n = len(positions)
        key = rj[keep] * n + fi[keep]
        key.sort()
        self.receiver, self.sender = np.divmod(key, n)
        self._built_at = positions.copy()
        self._range = range_m
        # Each of two UAVs may move skin / 2 (less the margin) before a pair could come
        # within range unlisted.
        half = 0.5 * skin * (1.0 - _MARGIN)
        self._half_skin2 = half * half
        self.builds += 1
