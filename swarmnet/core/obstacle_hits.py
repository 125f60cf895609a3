"""Every obstacle within range of N UAVs at once: ``ObstacleField.within`` for a batch.

``within_batch`` takes the candidates of ``obstacle_arrays.candidate_pairs`` (the grid and
the AABB pre-filter, the scalar one's floats), measures them by the closed forms
(``obstacle_arrays.surface_hits``) on a closed-form field or by FCL pair by pair otherwise,
and ranks each UAV's hits nearest first (``BatchHits``), as the scalar ``within`` lists them.
FCL is asked only where the closed form leaves it a chance to change the result: its
distance is never shorter than the closed form by more than ``fcl_floor``'s slack.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swarmnet.core.obstacle_arrays import ObstacleArrays, candidate_pairs, surface_hits
from swarmnet.core.types import Vec3

if TYPE_CHECKING:
    from swarmnet.core.geometry import ObstacleField


@dataclass(frozen=True, slots=True)
class BatchHits:
    """Every obstacle within range of each of N UAVs (``within`` per UAV), as flat pairs.

    Pair m is UAV ``uav[m]``'s hit number ``rank[m]`` (0 = nearest); pairs come UAV by UAV,
    nearest first, as ``ObstacleField.within`` lists them.
    """

    uav: np.ndarray
    """(P,) int64 UAV row, ascending."""
    rank: np.ndarray
    """(P,) int64 place of the hit in its UAV's list."""
    index: np.ndarray
    """(P,) int64 obstacle index."""
    distance: np.ndarray
    """(P,) signed distance, m."""
    normal: np.ndarray
    """(P, 3) outward unit normal."""
    width: int
    """The longest list (0 without any hit)."""

    def of(self, i: int) -> list[tuple[int, float, Vec3]]:
        """UAV ``i``'s hits as (index, distance, normal), nearest first (plain floats)."""
        at = np.flatnonzero(self.uav == i)
        return [
            (int(self.index[m]), float(self.distance[m]), tuple(self.normal[m].tolist()))
            for m in at
        ]


FCL_SLACK_M = 1e-2
"""With ``FCL_SLACK_REL``: how much shorter than the closed form FCL may measure, at most.
FCL's GJK stops short of the minimum, so its distance is never shorter than the exact one by
more than about 1e-3 m + 1e-4 of the distance (``tests/property/test_obstacle_arrays.py``,
random points and every world's obstacles; at a box's edge it is 2 % *longer*). Ten times that
margin: a pair whose closed form exceeds a bound by more than the slack cannot come under it
through FCL, so FCL is not asked (its answer could not change the result)."""


FCL_SLACK_REL = 1e-3


_FILTER_FROM = 16
"""``within_batch`` filters FCL's pairs by the closed form from this many pairs on (the filter's
array steps cost what a few FCL queries do)."""


def fcl_floor(closed_form: np.ndarray) -> np.ndarray:
    """A lower bound on FCL's distance given the closed-form distances ``closed_form``."""
    return closed_form - (FCL_SLACK_M + FCL_SLACK_REL * np.abs(closed_form))


def estimate(arrays: ObstacleArrays, q: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The closed-form distance of obstacle ``j[m]`` from ``q[m]`` in few array steps.

    Not the floats of ``surface_hits`` (other roundings, no normals): only a filter for FCL,
    whose slack (``fcl_floor``) is ten orders of magnitude wider than the difference.
    """
    out = np.empty(len(j))
    cyl = arrays.cylinder[j]
    has_cylinders, has_boxes = arrays.kinds
    if has_cylinders:
        c = np.flatnonzero(cyl) if has_boxes else slice(None)
        dxy = q[c, :2] - arrays.centre[j[c]]
        a = np.hypot(dxy[:, 0], dxy[:, 1]) - arrays.radius[j[c]]
        b = np.maximum(arrays.z_lo[j[c]] - q[c, 2], q[c, 2] - arrays.z_hi[j[c]])
        out[c] = np.where((a > 0.0) & (b > 0.0), np.hypot(a, b), np.maximum(a, b))
    if has_boxes:
        k = np.flatnonzero(~cyl) if has_cylinders else slice(None)
        e = np.abs(q[k] - arrays.box_centre[j[k]]) - arrays.half[j[k]]
        inner = e.max(axis=1)
        outer = np.linalg.norm(np.maximum(e, 0.0), axis=1)
        out[k] = np.where(inner > 0.0, outer, inner)
    return out


def within_batch(field: ObstacleField, positions: np.ndarray, max_range: float) -> BatchHits:
    """``field.within(p, max_range)`` for every row p of (N, 3) ``positions``.

    The same candidates pass (the AABB pre-filter written as the scalar one), the same
    distances come out (``surface_hits`` for a ``closed_form`` field, else ``field.query``
    pair by pair: FCL's own numbers, asked only where the closed form does not rule the pair
    out, see ``FCL_SLACK_M``), sorted the same way (stable by distance, index order on ties).
    """
    arrays = field.arrays
    if arrays.size == 0 or positions.shape[0] == 0:
        return NO_HITS
    ui, j, gap2 = candidate_pairs(arrays, positions, max_range)
    close = np.flatnonzero(gap2 < max_range * max_range)
    if close.size == 0:
        return NO_HITS
    ui, j, p = ui[close], j[close], positions[ui[close]]
    if field.closed_form:
        d, normal = surface_hits(arrays, p, j)
    else:
        if close.size > _FILTER_FROM:
            # FCL measures at least the closed form less the slack: farther pairs are no hits.
            ask = np.flatnonzero(fcl_floor(estimate(arrays, p, j)) < max_range)
            ui, j, p = ui[ask], j[ask], p[ask]
        d, normal = query_pairs(field, p, j)
    return ranked_hits(ui, j, d, normal, max_range)


def query_pairs(
    field: ObstacleField, p: np.ndarray, j: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``field.query(j[m], p[m])`` of every pair m: distances (M,) and normals (M, 3)."""
    found = [field.query(k, q) for k, q in zip(j.tolist(), p.tolist(), strict=True)]
    d = np.array([h.distance for h in found])
    return d, np.array([h.normal for h in found]).reshape(-1, 3)


def ranked_hits(
    ui: np.ndarray, j: np.ndarray, d: np.ndarray, normal: np.ndarray, max_range: float
) -> BatchHits:
    """The pairs (UAV ``ui``, obstacle ``j``; each UAV's in ascending ``j``) closer than
    ``max_range``, as ``BatchHits``: UAV by UAV, nearest first, index order on ties."""
    hit = np.flatnonzero(d < max_range)
    if hit.size == 0:
        return NO_HITS
    # Each UAV's candidates came in ascending index: a stable sort by (UAV, distance) keeps
    # that order on equal distances, as the scalar ``list.sort`` does.
    order = hit[np.lexsort((d[hit], ui[hit]))]
    ui = ui[order]
    counts = np.bincount(ui)
    starts = np.cumsum(counts) - counts
    rank = np.arange(ui.size) - starts[ui]
    return BatchHits(ui, rank, j[order], d[order], normal[order], int(counts.max()))


_EMPTY = np.zeros(0, dtype=np.int64)


NO_HITS = BatchHits(_EMPTY, _EMPTY, _EMPTY, np.zeros(0), np.zeros((0, 3)), 0)
"""No obstacle within range of any UAV."""
