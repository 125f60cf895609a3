"""``ObstacleField.nearest_distance`` for N points at once: the same floats, few FCL calls.

The scalar query grows a search radius (the field's cell, doubled up to ``max_range``) and
returns, at the first radius that holds it, the minimum of FCL's distances over the
obstacles whose AABB comes within that radius. Here the candidates of all points come from
``obstacle_arrays.candidate_pairs`` and each radius is one array step; the closed-form
distances (``surface_hits``) decide which pairs FCL is asked about: the closed-form nearest,
then only the pairs whose FCL distance could still be below that one's
(``obstacle_hits.fcl_floor``). The minimum is therefore FCL's own minimum over the same
candidates, bit for bit (``tests/property/test_batch_distance.py``), at about one FCL call a
point instead of one per candidate. A ``closed_form`` field takes the closed forms as they
are (what its ``query`` gives).
"""

from __future__ import annotations

import math

import numpy as np

from swarmnet.core.geometry import ObstacleField
from swarmnet.core.obstacle_arrays import ObstacleArrays, candidate_pairs, surface_hits
from swarmnet.core.obstacle_hits import FCL_SLACK_M, FCL_SLACK_REL, estimate, fcl_floor

SMALL_N = 16
"""Up to this many points the scalar query runs point by point (measured: 9 UAVs of
forest9_3d 95 us a loop that way against 130 us batched; 25 UAVs 450 against 270)."""


def nearest_distance_batch(
    field: ObstacleField, positions: np.ndarray, max_range: float
) -> np.ndarray:
    """``field.nearest_distance(p, max_range)`` of every row of (N, 3) ``positions``.

    A row holding a NaN (no sample) gets inf, as do rows with no obstacle within range.
    """
    n = positions.shape[0]
    out = np.full(n, math.inf)
    finite = np.flatnonzero(np.isfinite(positions).all(axis=1))
    if not len(field) or finite.size == 0:
        return out
    if finite.size <= SMALL_N or not max_range < 1e6:
        # A few UAVs: the scalar queries cost less than the array steps' overhead. An
        # unbounded search (the scalar's last resort, every obstacle) is rare: keep it.
        for i in finite.tolist():
            q = positions[i].tolist()
            out[i] = field.nearest_distance((q[0], q[1], q[2]), max_range)
        return out
    p = positions[finite]
    arrays = field.arrays
    ui, j, gap2 = candidate_pairs(arrays, p, max_range)
    keep = np.flatnonzero(gap2 < max_range * max_range)
    ui, j, gap2 = ui[keep], j[keep], gap2[keep]
    if field.closed_form:
        closed, _ = surface_hits(arrays, p[ui], j)
        exact = closed
    else:
        closed = estimate(arrays, p[ui], j)
        exact = np.full(len(j), math.nan)
    floor = fcl_floor(closed)
    points = p.tolist()
    open_rows = np.ones(len(p), dtype=bool)
    radius = min(field.cell_m, max_range)
    while True:
        # This radius's candidates of the rows not settled yet, row by row.
        at = np.flatnonzero((gap2 < radius * radius) & open_rows[ui])
        if at.size:
            rows, first = np.unique(ui[at], return_index=True)
            # The closed-form nearest of each row (its first minimum), then every pair whose
            # FCL distance may come under that one's FCL distance.
            nearest = _first_min(closed[at], first)
            _ask(field, exact, at[nearest], ui, j, points)
            bound = np.repeat(exact[at[nearest]], np.diff(np.append(first, at.size)))
            _ask(field, exact, at[floor[at] <= bound], ui, j, points)
            best = np.fmin.reduceat(exact[at], first)  # the pairs not asked are NaN
            settled = best <= radius
            out[finite[rows[settled]]] = best[settled]
            open_rows[rows[settled]] = False
        if radius >= max_range or not open_rows.any():
            return out
        radius = min(radius * 2.0, max_range)


def nearest_floor_batch(
    field: ObstacleField, positions: np.ndarray, max_range: float
) -> np.ndarray:
    """A lower bound on ``nearest_distance_batch(field, positions, max_range)``, row by row,
    without any FCL call: a row's value is FCL's distance of one of its candidates (or inf),
    never below the least ``fcl_floor`` of their closed forms (their closed forms themselves
    on a ``closed_form`` field). inf for rows without a candidate (NaN rows included), -inf
    for every finite row of an unbounded search (no candidates to bound it by).
    """
    n = positions.shape[0]
    out = np.full(n, math.inf)
    finite = np.flatnonzero(np.isfinite(positions).all(axis=1))
    if not len(field) or finite.size == 0:
        return out
    if not max_range < 1e6:
        out[finite] = -math.inf
        return out
    p = positions[finite]
    arrays = field.arrays
    ui, j, gap2 = candidate_pairs(arrays, p, max_range)
    keep = np.flatnonzero(gap2 < max_range * max_range)
    if keep.size == 0:
        return out
    ui, j = ui[keep], j[keep]
    if field.closed_form:
        floor, _ = surface_hits(arrays, p[ui], j)
    else:
        floor = fcl_floor(estimate(arrays, p[ui], j))
    # candidate_pairs gives each row's pairs together, rows ascending: one minimum per run.
    rows, first = np.unique(ui, return_index=True)
    out[finite[rows]] = np.minimum.reduceat(floor, first)
    return out


def _first_min(values: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Index into ``values`` of each segment's minimum (segments begin at ``starts``)."""
    lowest = np.minimum.reduceat(values, starts)
    segment = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(values))))
    hit = np.flatnonzero(values == lowest[segment])
    return hit[np.unique(segment[hit], return_index=True)[1]]


def _ask(
    field: ObstacleField,
    exact: np.ndarray,
    pairs: np.ndarray,
    ui: np.ndarray,
    j: np.ndarray,
    points: list[list[float]],
) -> None:
    """Fill ``exact[m]`` with FCL's distance for the pairs m not measured yet."""
    todo = pairs[np.isnan(exact[pairs])]
    for m, row, k in zip(todo.tolist(), ui[todo].tolist(), j[todo].tolist(), strict=True):
        q = points[row]
        exact[m] = field.distance_fcl(k, (q[0], q[1], q[2]))


_NEAR_CELL_M = 1.0
"""``NearGrid``'s cell: fine enough that a forest's trees mark a few per cent of the area."""

_NEAR_MAX_CELLS = 1 << 22
"""A wider field takes larger cells (the grid stays a few MB)."""


class NearGrid:
    """Which points may have an FCL distance below ``distance`` to some obstacle: a boolean
    grid over the horizontal plane, cheap enough to ask about every UAV every loop.

    A point is *near* when its cell has an obstacle whose AABB comes within ``reach`` of the
    cell, ``reach`` chosen so that FCL's distance (never below ``fcl_floor`` of the exact one,
    which is at least the AABB gap) cannot be below ``distance`` from farther away. Points
    not near are certainly not within ``distance``; the near ones need the exact query.
    """

    def __init__(self, field: ObstacleField, distance: float) -> None:
        self.reach = (max(distance, 0.0) + FCL_SLACK_M) / (1.0 - FCL_SLACK_REL) * (1.0 + 1e-9)
        obstacles = field.obstacles
        cell = _NEAR_CELL_M
        if obstacles:
            lo, hi = field.arrays.lo.min(axis=0), field.arrays.hi.max(axis=0)
            area = float(np.prod(hi[:2] - lo[:2] + 2.0 * (self.reach + 2.0 * cell)))
            cell = max(cell, math.sqrt(area / _NEAR_MAX_CELLS))
        self._cell = cell
        rows, origin, shape = ObstacleArrays(obstacles, cell).table(self.reach)
        self._near = rows[:, 0] >= 0  # the last row (off the grid) is empty: not near
        self._near_list: list[bool] = self._near.tolist()
        self._origin = origin.astype(float)
        self._shape = shape.astype(float)
        self._width = int(shape[1])

    def rows(self, positions: np.ndarray) -> np.ndarray:
        """Indices of the rows of (N, 3) ``positions`` that are near (NaN rows never are)."""
        if len(positions) <= SMALL_N:
            return self._rows_one_by_one(positions)
        cell = np.floor(positions[:, :2] / self._cell) - self._origin
        inside = (cell >= 0.0) & (cell < self._shape)  # NaN: False
        inside = inside[:, 0] & inside[:, 1]
        at = np.where(inside, cell[:, 0] * self._width + cell[:, 1], -1.0).astype(np.int64)
        return np.flatnonzero(self._near[at])

    def _rows_one_by_one(self, positions: np.ndarray) -> np.ndarray:
        """``rows`` for a few points in plain floats: the same divisions, floors and cell
        numbers (a few UAVs' ten array steps cost more than the loop)."""
        size, (ox, oy), (sx, sy), width = (
            self._cell,
            self._origin.tolist(),
            self._shape.tolist(),
            self._width,
        )
        near = self._near_list
        found = []
        for i, p in enumerate(positions.tolist()):
            x, y = p[0], p[1]
            if not (math.isfinite(x) and math.isfinite(y)):
                continue  # off the grid, as the array path's comparisons make it
            cx, cy = math.floor(x / size) - ox, math.floor(y / size) - oy
            if 0.0 <= cx < sx and 0.0 <= cy < sy and near[int(cx * width + cy)]:
                found.append(i)
        return np.array(found, dtype=np.int64)
