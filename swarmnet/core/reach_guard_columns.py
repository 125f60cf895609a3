"""``ReachGuard`` over columns: a batch of deliveries noted at once (issue 13).

The guard of ``swarmnet.core.column_agent.ColumnAgent`` (realtime UAVs of large swarms): the
newest known positions and stamps of the other UAVs are numpy columns, ``note_rows`` takes a
batch of deliveries in one vectorized pass, and ``scale`` finds the UAVs a full step could
come near in one, then judges the shorter steps on those few in plain Python, as
``ReachGuard.scale`` does (same comparisons on the same values). Below ~30 UAVs numpy's per-call
cost exceeds what this saves, so smaller swarms keep ``ReachGuard``'s lists.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.reach_guard import FUTURE_TOLERANCE_S, SILENT_S, ReachGuard
from swarmnet.core.types import Vec3


class ColumnGuard(ReachGuard):
    """``ReachGuard`` with its records as columns (module docstring)."""

    _ids: np.ndarray
    _positions: np.ndarray
    _stamps: np.ndarray

    @classmethod
    def like(cls, guard: ReachGuard) -> ColumnGuard:
        """The same guard (records, counters) as columns."""
        new = cls.__new__(cls)
        new.params = guard.params
        new._row = dict(guard._row)
        new._ids = np.array(sorted(new._row, key=new._row.__getitem__), np.int64)
        new.positions = list(guard.positions)
        new.stamps = list(guard.stamps)
        new.newest, new.scaled, new.held = guard.newest, guard.scaled, guard.held
        return new

    @property
    def positions(self) -> list[Vec3]:
        """Newest known position of each other UAV (in id order), m."""
        return [tuple(p) for p in self._positions.tolist()]

    @positions.setter
    def positions(self, value: Sequence[Vec3]) -> None:
        """Only ``__init__`` of the base class sets it (the columns are the record)."""
        self._positions = np.array(value, np.float64).reshape(len(value), 3)

    @property
    def stamps(self) -> list[float]:
        """When each of ``positions`` was true (loop time), s."""
        return self._stamps.tolist()

    @stamps.setter
    def stamps(self, value: Sequence[float]) -> None:
        """Only ``__init__`` of the base class sets it (the columns are the record)."""
        self._stamps = np.array(value, np.float64).reshape(len(value))

    def _take(self, row: int, stamp: float, position: Vec3) -> None:
        """``ReachGuard._take`` on the columns."""
        if stamp > self._stamps[row]:
            self._stamps[row] = stamp
            self._positions[row] = position
            if stamp > self.newest:
                self.newest = stamp

    def note_rows(self, rows: OdometryRows, now: float) -> None:
        """``note`` for every row, in order."""
        n = len(rows)
        if not n or not len(self._ids):
            return
        if n == len(self._ids) and (rows.ids == self._ids).all() and self._note_all(rows, now):
            return
        at = np.minimum(np.searchsorted(self._ids, rows.ids), len(self._ids) - 1)
        ok = (self._ids[at] == rows.ids) & (rows.stamp <= now + FUTURE_TOLERANCE_S)
        ok &= rows.stamp > self._stamps[at]
        if not ok.any():
            return
        where = at[ok]
        if len(set(where.tolist())) != len(where):  # a sender twice: the first newest wins
            for i in np.flatnonzero(ok).tolist():
                self._take(int(at[i]), float(rows.stamp[i]), tuple(rows.position[i].tolist()))
            return
        stamps = rows.stamp[ok]
        self._stamps[where] = stamps
        self._positions[where] = rows.position[ok]
        newest = float(stamps.max())
        if newest > self.newest:
            self.newest = newest

    def _note_all(self, rows: OdometryRows, now: float) -> bool:
        """``note_rows`` of a batch from every UAV the guard follows, in its order (a
        realtime UAV's usual loop), when each entry is newer and none from the future: the
        whole columns written. False (nothing written) otherwise: the general pass decides."""
        stamps = rows.stamp
        if not ((stamps <= now + FUTURE_TOLERANCE_S) & (stamps > self._stamps)).all():
            return False
        self._stamps[:] = stamps
        self._positions[:] = rows.position
        newest = float(stamps.max())
        if newest > self.newest:
            self.newest = newest
        return True

    def scale(self, position: Vec3, step: Vec3, t: float, dt: float) -> float:
        """The largest of ``SCALES`` of ``step`` (m, from ``position`` at loop time ``t``) whose
        end is clear of every other UAV at ``t + dt``; 0.0 when only a hold is."""
        p = self.params
        clearance, speed, fresh_s = p.clearance_m, p.speed_mps, p.fresh_s
        x, y, z = position
        sx, sy, sz = step
        room = clearance + math.sqrt(sx * sx + sy * sy + sz * sz)
        end = t + dt
        standing = speed * dt
        silent_before = self.newest - SILENT_S
        # Only UAVs that a full step could bring inside the clearance can refuse a step.
        stamps = self._stamps
        reach_all = np.where(stamps < silent_before, standing, speed * np.abs(end - stamps))
        q = self._positions
        dx, dy, dz = q[:, 0] - x, q[:, 1] - y, q[:, 2] - z
        d_all = np.sqrt(dx * dx + dy * dy + dz * dz)
        close = np.flatnonzero(d_all - reach_all < room)
        if not len(close):
            return 1.0
        near = [
            (qx, qy, qz, reach, d, abs(t - stamp) <= fresh_s)
            for (qx, qy, qz), reach, d, stamp in zip(
                q[close].tolist(),
                reach_all[close].tolist(),
                d_all[close].tolist(),
                stamps[close].tolist(),
                strict=True,
            )
        ]
        return self._largest_share(position, step, near, clearance)
