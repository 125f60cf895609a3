"""The radio-reach edges of one loop (``radio.reach.reach_matrix``'s, as an edge list i < j).

The streaming evaluator (``swarmnet.evaluator``) asks for them every loop of the final
quarter: all pairs at once up to ``_PAIRS_UP_TO`` UAVs, in row blocks above, or from a grid
of candidates when the swarm is many radio ranges wide. A ``ReachCandidates`` kept from loop
to loop spares the grid search while no UAV has moved far (``ReachCandidates``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmnet.core.pairs import all_pairs, close_pairs, pair_distance
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.reach import distance_loss_array

DENSE_LIMIT = 256
"""Up to this many UAVs a final-quarter loop's reach is also built as an (N, N) matrix and
reduced by ``core.metrics`` (exactly today's numbers); above, by ``core.graph_metrics``."""

_REACH_CELLS = 1 << 20
"""Pairs per block of the reach computation: its temporaries are a few times 8 MB."""

_PAIRS_UP_TO = 1024
"""Up to this many UAVs ``reach_edges`` measures the N (N - 1) / 2 pairs as one list (its
index arrays, kept by ``pairs.all_pairs``, are 8 MB at 1024); above, in row blocks."""

_GRID_CELLS = 16.0
"""A swarm this many radio ranges squared wide finds its links with the grid instead."""


_MARGIN = 0.1
"""``ReachCandidates`` keeps the pairs within (1 + 2 * this) radio ranges: at 1000 UAVs and a
20 m radio a flock moves ~0.2 m a loop, so a search serves ~10 loops for 1.3x the pairs."""


class ReachCandidates:
    """The pairs (i < j, in (i, j) order) that may be within range while no UAV has moved
    ``margin`` from where they were found: a superset of any such loop's links.

    Found within ``range + 2 * margin`` (a hair more, for rounding), so by the triangle
    inequality every pair within range of a loop whose UAVs each moved less than ``margin``
    is among them; the same UAVs must have positions (a NaN row starts a new search).
    """

    def __init__(self) -> None:
        self._anchor = np.zeros((0, 3))
        self._finite = np.zeros(0, dtype=bool)
        self._range = math.nan
        self.i = self.j = np.zeros(0, dtype=np.int64)
        self.searches = 0
        """How many times the pairs were searched for (the rest of the loops reused them)."""

    def pairs(self, positions: np.ndarray, range_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Candidate pairs for this loop's (N, 3) ``positions`` and radio ``range_m``."""
        margin = _MARGIN * range_m
        finite = np.isfinite(positions).all(axis=1)
        if range_m == self._range and np.array_equal(finite, self._finite):
            moved = positions[finite] - self._anchor[finite]
            moved *= moved
            if (moved[:, 0] + moved[:, 1] + moved[:, 2]).max(initial=0.0) < margin * margin:
                return self.i, self.j
        reach = (range_m + 2.0 * margin) * (1.0 + 1e-9) + 1e-9
        self.i, self.j, _ = close_pairs(positions, reach)
        self._anchor, self._finite, self._range = positions.copy(), finite, range_m
        self.searches += 1
        return self.i, self.j


def reach_edges(
    channel: RadioChannel,
    positions: np.ndarray,
    ids: Sequence[int],
    candidates: ReachCandidates | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Edges (i < j) of ``radio.reach.reach_matrix`` for one loop, in row blocks or by grid.

    The same operations on the same pairs as ``reach_matrix`` (so the same edges, bit for
    bit), ``_REACH_CELLS`` pairs at a time: a radio range often covers much of a swarm, so
    its links are nearly N^2 / 2 anyway; the memory stays O(N * block). A large swarm at
    least ``_GRID_CELLS`` ranges squared wide takes its candidates from the grid instead,
    or from ``candidates`` (kept by the caller from loop to loop) while they hold.
    """
    params = channel.params
    n = len(positions)
    blacked, groups = channel.link_faults()
    faults = bool(blacked or groups)
    if faults:
        on = np.array([uid not in blacked for uid in ids])
        group = np.array([groups.get(uid, -1) for uid in ids])
    finite = positions[np.isfinite(positions).all(axis=1)]
    if n > DENSE_LIMIT and len(finite):
        span = (finite.max(axis=0) - finite.min(axis=0)) / params.range_m
        if float(np.prod(np.maximum(span[:2], 1.0))) >= _GRID_CELLS:
            # A range short against the swarm's extent: the grid's candidates are few.
            # close_pairs' distances are reach_matrix's: sqrt of the squares summed in order.
            if candidates is None:
                i, j, distance = close_pairs(
                    positions, float(np.nextafter(params.range_m, math.inf))
                )
            else:
                i, j = candidates.pairs(positions, params.range_m)
                distance = pair_distance(positions, i, j)
            with np.errstate(invalid="ignore"):
                linked = (distance <= params.range_m) & (
                    distance_loss_array(distance, params) <= params.reach_max_loss
                )
            if faults:
                linked &= on[i] & on[j] & (group[i] == group[j])
            return i[linked], j[linked]
    if n <= _PAIRS_UP_TO:
        # Every pair i < j once, in reach_matrix's (row-major) order: half the block's
        # distances, the channel's loss only for those within range, no triangle mask.
        i, j = all_pairs(n)
        distance = pair_distance(positions, i, j)
        with np.errstate(invalid="ignore"):
            near = np.flatnonzero(distance <= params.range_m)  # NaN: False
        near = near[distance_loss_array(distance[near], params) <= params.reach_max_loss]
        i, j = i[near], j[near]
        if faults:
            kept = on[i] & on[j] & (group[i] == group[j])
            i, j = i[kept], j[kept]
        return i, j
    rows = max(1, _REACH_CELLS // max(n, 1))
    i_parts, j_parts = [], []
    for a in range(0, n, rows):
        b = min(n, a + rows)
        # Rows a..b against columns a.. only: the pairs with j > i, and the block's own
        # lower triangle masked off below.
        delta = positions[a:b, None, :] - positions[None, a:, :]
        delta *= delta
        # reach_matrix's sqrt(sum(delta * delta, axis=-1)): numpy sums the three squares left
        # to right, so column adds are the same floats (pairs.pair_distance), 4x quicker.
        distance = np.sqrt((delta[..., 0] + delta[..., 1]) + delta[..., 2])
        with np.errstate(invalid="ignore"):
            linked = distance <= params.range_m  # NaN: False
            linked &= distance_loss_array(distance, params) <= params.reach_max_loss
        if faults:
            linked &= on[a:b, None] & on[None, a:] & (group[a:b, None] == group[None, a:])
        linked[:, : b - a] &= np.triu(np.ones((b - a, b - a), dtype=bool), k=1)
        i, j = np.nonzero(linked)
        i_parts.append(i + a)
        j_parts.append(j + a)
    if not i_parts:
        empty = np.zeros(0, dtype=np.intp)
        return empty, empty
    return np.concatenate(i_parts), np.concatenate(j_parts)


__all__ = ["DENSE_LIMIT", "ReachCandidates", "reach_edges"]
