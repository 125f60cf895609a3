"""Closed-form obstacle distances (vertical cylinders, boxes) for one point and for N at once.

One formula, written twice: ``surface_hit`` on plain floats (what ``ObstacleField.query``
and so ``ObstacleField.within`` use for one UAV, with ``closed_form=True``) and
``surface_hits`` on arrays (what ``obstacle_hits.within_batch`` uses for N UAVs), with the same
floating-point operations in the same order, so a UAV's hits are bit for bit the same alone
or in a batch (``tests/property/test_obstacle_arrays.py`` proves it). FCL stays the default
and the reference: the same tests check the closed forms against ``fcl.distance`` (within 1e-3
m + 1e-4 of the distance: FCL's GJK is the less exact), and ``obstacle_hits.within_batch`` on
an FCL field asks FCL pair by pair, so its hits are the scalar ones there too.

Signed distance, nearest surface point and outward unit normal of a point ``p``:

* cylinder: radial excess ``a = |p - axis| - radius``, vertical excess ``b`` past the nearer
  cap. Outside on the side (``a > 0 >= b``) or over a cap (``b > 0 >= a``) the distance is
  the excess, round the rim (both > 0) ``sqrt(a*a + b*b)``; inside, the larger (less
  negative) of the two, the side on a tie. On the axis the horizontal direction is +x.
* box: per axis ``e = |p - centre| - half size``. Outside, the distance to the box is the
  length of the positive parts; inside, the largest ``e`` (first axis on a tie), along it.

``ObstacleArrays`` holds a world's obstacles as arrays with a grid of candidates per cell, and
``candidate_pairs`` finds each UAV's candidates through it; the batched query built on them
(``within_batch``, when FCL is asked) is ``swarmnet.core.obstacle_hits``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmnet.core.types import Box, Cylinder, Obstacle, Vec3

_AXIS_EPS = 1e-12
"""Closer than this to a cylinder's axis, the horizontal direction is taken as +x."""


def aabb(obstacle: Obstacle) -> tuple[Vec3, Vec3]:
    """Axis-aligned bounding box ``(lo, hi)`` of a cylinder or a box."""
    if isinstance(obstacle, Cylinder):
        r = obstacle.radius
        return (
            (obstacle.x - r, obstacle.y - r, obstacle.z_min),
            (obstacle.x + r, obstacle.y + r, obstacle.z_max),
        )
    c, s = obstacle.center, obstacle.size
    return (
        (c[0] - s[0] / 2, c[1] - s[1] / 2, c[2] - s[2] / 2),
        (c[0] + s[0] / 2, c[1] + s[1] / 2, c[2] + s[2] / 2),
    )


def surface_hit(obstacle: Obstacle, p: Vec3) -> tuple[float, Vec3, Vec3]:
    """Signed distance (negative inside), nearest surface point and outward normal."""
    if isinstance(obstacle, Cylinder):
        dx, dy = p[0] - obstacle.x, p[1] - obstacle.y
        rho = math.sqrt(dx * dx + dy * dy)
        a = rho - obstacle.radius
        below, above = obstacle.z_min - p[2], p[2] - obstacle.z_max
        b = above if above > below else below
        uz = 1.0 if above > below else -1.0
        if rho > _AXIS_EPS:
            ux, uy = dx / rho, dy / rho
        else:
            ux, uy = 1.0, 0.0
        if a > 0.0 and b > 0.0:
            d = math.sqrt(a * a + b * b)
            n = (ux * a / d, uy * a / d, uz * b / d)
        elif a > 0.0 or (b <= 0.0 and a >= b):
            d, n = a, (ux, uy, 0.0)
        else:
            d, n = b, (0.0, 0.0, uz)
    else:
        c, s = obstacle.center, obstacle.size
        e = [abs(p[k] - c[k]) - s[k] / 2 for k in range(3)]
        sign = [1.0 if p[k] - c[k] >= 0.0 else -1.0 for k in range(3)]
        if e[0] > 0.0 or e[1] > 0.0 or e[2] > 0.0:
            q = [x if x > 0.0 else 0.0 for x in e]
            d = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2])
            n = (sign[0] * q[0] / d, sign[1] * q[1] / d, sign[2] * q[2] / d)
        else:
            axis = 0
            if e[1] > e[axis]:
                axis = 1
            if e[2] > e[axis]:
                axis = 2
            d = e[axis]
            n = (
                sign[0] if axis == 0 else 0.0,
                sign[1] if axis == 1 else 0.0,
                sign[2] if axis == 2 else 0.0,
            )
    point = (p[0] - n[0] * d, p[1] - n[1] * d, p[2] - n[2] * d)
    return d, point, n


class ObstacleArrays:
    """A world's cylinders and boxes as arrays, with a grid of candidates per cell.

    ``cylinder[j]`` says which formula obstacle j takes; ``centre`` (x, y) is the cylinder's
    axis or the box's centre; ``radius`` a cylinder's, ``half`` a box's half sizes, ``z_lo``
    / ``z_hi`` the vertical extent of either. ``lo`` / ``hi`` are the AABBs exactly as
    ``aabb`` computes them (the pre-filter ``ObstacleField.within`` applies).
    """

    def __init__(self, obstacles: Sequence[Obstacle], cell_m: float = 5.0) -> None:
        m = len(obstacles)
        self.size = m
        self.cylinder = np.array([isinstance(o, Cylinder) for o in obstacles], dtype=bool)
        self.centre = np.zeros((m, 2))
        self.radius = np.zeros(m)
        self.half = np.zeros((m, 3))
        self.box_size = np.zeros((m, 3))
        self.box_centre = np.zeros((m, 3))
        self.z_lo = np.zeros(m)
        self.z_hi = np.zeros(m)
        for j, o in enumerate(obstacles):
            if isinstance(o, Cylinder):
                self.centre[j] = (o.x, o.y)
                self.radius[j] = o.radius
                self.z_lo[j], self.z_hi[j] = o.z_min, o.z_max
            else:
                assert isinstance(o, Box)
                self.centre[j] = o.center[:2]
                self.box_centre[j] = o.center
                self.box_size[j] = o.size
                self.half[j] = (o.size[0] / 2, o.size[1] / 2, o.size[2] / 2)
                self.z_lo[j] = o.center[2] - o.size[2] / 2
                self.z_hi[j] = o.center[2] + o.size[2] / 2
        boxes = [aabb(o) for o in obstacles]
        self.lo = np.array([b[0] for b in boxes], dtype=float).reshape(m, 3)
        self.hi = np.array([b[1] for b in boxes], dtype=float).reshape(m, 3)
        self.cell = cell_m
        self._tables: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.kinds = (bool(self.cylinder.any()), bool((~self.cylinder).any()))
        """Whether there are cylinders, boxes (a forest skips the box formulas)."""

    def table(self, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Candidates per cell for queries of ``radius``: every obstacle whose AABB comes
        within ``radius`` (horizontally, with a margin for rounding) of the cell, ascending,
        padded with -1.

        Returns ``(rows, origin, shape)``: cell (ix, iy) is row ``(ix - origin[0]) *
        shape[1] + (iy - origin[1])``; the last row, empty, serves every cell off the grid.
        """
        found = self._tables.get(radius)
        if found is not None:
            return found
        size = self.cell
        reach = radius * (1.0 + 1e-9) + 1e-9
        grow = math.ceil(reach / size) + 1
        flo = np.floor(self.lo[:, :2] / size).astype(np.int64) - grow
        fhi = np.floor(self.hi[:, :2] / size).astype(np.int64) + grow
        origin = flo.min(axis=0, initial=0)
        shape = fhi.max(axis=0, initial=0) - origin + 1
        # Every (obstacle, cell) of each obstacle's range of cells, obstacle by obstacle,
        # then x, then y: the gaps of the scalar rule max(lo - cell's far side, 0, cell's
        # near side - hi) per axis, the same floats, kept where within reach.
        nx, ny = fhi[:, 0] - flo[:, 0] + 1, fhi[:, 1] - flo[:, 1] + 1
        per = nx * ny
        j = np.repeat(np.arange(self.size), per)
        k = np.arange(int(per.sum())) - np.repeat(np.cumsum(per) - per, per)
        ix = flo[j, 0] + k // ny[j]
        iy = flo[j, 1] + k % ny[j]
        gx = np.maximum(np.maximum(self.lo[j, 0] - (ix + 1) * size, 0.0), ix * size - self.hi[j, 0])
        gy = np.maximum(np.maximum(self.lo[j, 1] - (iy + 1) * size, 0.0), iy * size - self.hi[j, 1])
        keep = gx * gx + gy * gy <= reach * reach
        cell = ((ix - origin[0]) * shape[1] + (iy - origin[1]))[keep]
        j = j[keep]
        by = np.argsort(cell, kind="stable")  # each cell's obstacles stay ascending
        cell, j = cell[by], j[by]
        count = np.bincount(cell, minlength=int(shape[0] * shape[1]) + 1)
        rank = np.arange(len(cell)) - (np.cumsum(count) - count)[cell]
        rows = np.full((len(count), max(1, int(count.max(initial=0)))), -1, dtype=np.int64)
        rows[cell, rank] = j
        found = (rows, origin, shape)
        self._tables[radius] = found
        return found


def surface_hits(
    arrays: ObstacleArrays, p: np.ndarray, index: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``surface_hit`` of obstacle ``index[m]`` at point ``p[m]`` for every m: distances (M,)
    and normals (M, 3), the same floats."""
    has_cylinders, has_boxes = arrays.kinds
    if not has_boxes:
        return _cylinder_hits(arrays, p, index)
    if not has_cylinders:
        return _box_hits(arrays, p, index)
    d = np.empty(len(index))
    n = np.empty((len(index), 3))
    cyl = arrays.cylinder[index]
    d[cyl], n[cyl] = _cylinder_hits(arrays, p[cyl], index[cyl])
    box = ~cyl
    d[box], n[box] = _box_hits(arrays, p[box], index[box])
    return d, n


def _cylinder_hits(
    arrays: ObstacleArrays, q: np.ndarray, j: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``surface_hit`` of cylinders ``j`` at points ``q``."""
    dxy = q[:, :2] - arrays.centre[j]
    sq = dxy * dxy
    rho = np.sqrt(sq[:, 0] + sq[:, 1])
    a = rho - arrays.radius[j]
    z = q[:, 2]
    below, above = arrays.z_lo[j] - z, z - arrays.z_hi[j]
    up = above > below
    b = np.where(up, above, below)
    off_axis = rho > _AXIS_EPS
    u = np.where(off_axis[:, None], dxy / np.where(off_axis, rho, 1.0)[:, None], _PLUS_X)
    a_out, b_out = a > 0.0, b > 0.0
    rim = a_out & b_out
    side = ~rim & (a_out | (~b_out & (a >= b)))
    n = np.empty((len(j), 3))
    if rim.any():
        rd = np.sqrt(a * a + b * b)
        d = np.where(rim, rd, np.where(side, a, b))
        rs = np.where(rim, rd, 1.0)
        flat = np.where(side[:, None], u, 0.0)
        n[:, :2] = np.where(rim[:, None], u * a[:, None] / rs[:, None], flat)
        n[:, 2] = np.where(rim, uz(up) * b / rs, np.where(side, 0.0, uz(up)))
    else:
        d = np.where(side, a, b)
        n[:, :2] = np.where(side[:, None], u, 0.0)
        n[:, 2] = np.where(side, 0.0, uz(up))
    return d, n


def uz(up: np.ndarray) -> np.ndarray:
    """The cap's outward direction: +1 above the cylinder's middle, else -1."""
    return np.where(up, 1.0, -1.0)


_PLUS_X = np.array([1.0, 0.0])


def _box_hits(
    arrays: ObstacleArrays, q: np.ndarray, j: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``surface_hit`` of boxes ``j`` at points ``q``."""
    rel = q - arrays.box_centre[j]
    e = np.abs(rel) - arrays.half[j]
    sign = np.where(rel >= 0.0, 1.0, -1.0)
    pos = np.where(e > 0.0, e, 0.0)
    outside = (e > 0.0).any(axis=1)
    sq = pos * pos
    od = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
    axis = np.argmax(e, axis=1)  # the first of equal maxima, as the scalar loop keeps
    inner = e[np.arange(len(j)), axis]
    d = np.where(outside, od, inner)
    face = np.where(axis[:, None] == _AXES, sign, 0.0)
    n = np.where(outside[:, None], sign * pos / np.where(outside, od, 1.0)[:, None], face)
    return d, n


_AXES = np.arange(3)[None, :]


def candidate_pairs(
    arrays: ObstacleArrays, positions: np.ndarray, max_range: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(uav row, obstacle index, squared AABB gap) of every obstacle near each position.

    Every obstacle whose AABB is closer than ``max_range`` to a row is among them, each row's
    in ascending index; the gap is ``ObstacleField``'s scalar pre-filter, the same floats.
    """
    rows, origin, shape = arrays.table(max_range)
    cell = np.floor(positions[:, :2] / arrays.cell).astype(np.int64) - origin
    inside = ((cell >= 0) & (cell < shape)).all(axis=1)
    cand = rows[np.where(inside, cell[:, 0] * shape[1] + cell[:, 1], -1)]  # (N, C)
    ui, ci = np.nonzero(cand >= 0)
    j = cand[ui, ci]
    p = positions[ui]
    # The scalar pre-filter: max(lo - p, 0.0, p - hi) per axis, squared and summed.
    gap = arrays.lo[j] - p
    gap = np.where(gap < 0.0, 0.0, gap)
    over = p - arrays.hi[j]
    gap = np.where(over > gap, over, gap)
    gap *= gap
    return ui, j, gap[:, 0] + gap[:, 1] + gap[:, 2]
