"""One UAV's neighbour table as columns sorted by id, heard a batch at a time.

``SwarmAgent`` kept a dict of ``Odometry`` per neighbour and took each entry in through a
chain of Python calls (refusal checks, the newer-``seq`` rule, the reach guard's note, the
lateness): ~1.6 µs an entry, 63 entries a loop at 64 UAVs, and the neighbour list was rebuilt
entry by entry every loop (issue 13). Here the table is a handful of numpy columns, one row per
neighbour in ascending id (the order ``SwarmAgent.neighbours`` hands them to Algorithm 1), and a
batch of distinct senders is checked and written with one vectorized pass. A batch in which a
sender comes twice (its second entry is checked against its first) or a batch of a few entries
(numpy's per-call cost exceeds the work) goes entry by entry, over the same columns, with the
same rules: ``tests/property/test_neighbour_table.py`` holds both against the dict agent. A
realtime UAV's usual batch, every neighbour of the table once in its order and each entry
newer, is checked and written whole columns at a time (~15 against ~38 µs at 63 entries).

The rules are ``SwarmAgent``'s (its module docstring): refused as ``future``, ``stale`` or
``seq_jump`` in that order; taken only with a higher ``seq`` than the known entry; "joined" events
in the order entries were taken in, "lost" in the order the neighbours joined (the dict's
insertion order). Every comparison is the scalar one on the same float64 values, so
``swarm sim`` and lockstep trajectories are unchanged bit for bit.
"""

from __future__ import annotations

import math
from itertools import repeat

import numpy as np

from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.types import Odometry

FUTURE_TOLERANCE_S = 0.25
"""How far past the receiver's ``now`` a stamp may be (``swarmnet.core.agent``)."""
SEQ_SLACK = 2
"""Extra ``seq`` steps allowed beyond one per loop of stamp time (``swarmnet.core.agent``)."""
VECTOR_FROM = 8
"""Batches of at least this many distinct senders are heard vectorized."""


class NeighbourTable:
    """The newest odometry of each neighbour, its receive time, lateness and join order."""

    def __init__(self, timeout_s: float, loop_period_s: float) -> None:
        self.timeout_s = timeout_s
        self.loop_period_s = loop_period_s
        self.ids = np.zeros(0, np.int64)
        """(M,) ascending neighbour ids."""
        self.seq = np.zeros(0, np.int64)
        self.stamp = np.zeros(0)
        self.position = np.zeros((0, 3))
        self.velocity = np.zeros((0, 3))
        self.received = np.zeros(0)
        """When each entry was taken in (the receiver's ``now``)."""
        self.late = np.zeros(0)
        """The entry's lateness when more than a loop (``swarmnet.core.staleness``), else 0."""
        self.order = np.zeros(0, np.int64)
        """When the neighbour joined, as a counter (what a dict's insertion order is)."""
        self.best = np.zeros(0)
        """Each neighbour's best goal distance so far, m (inf: not tracked yet)."""
        self.since = np.zeros(0)
        """When it last got ``progress_m`` closer than that, s."""
        self.kept: dict[int, tuple[float, float]] = {}
        """``best`` and ``since`` of neighbours no longer in the table: a straggler at the
        edge of radio range that drops out and back in is not new, to be waited for again."""
        self._joins = 0
        self._row: dict[int, int] = {}
        """Id to row, rebuilt when rows move (a join or a loss)."""

    def __len__(self) -> int:
        return len(self.ids)

    def slot(self, uav_id: int) -> int:
        """The row of ``uav_id``, or -1."""
        return self._row.get(uav_id, -1)

    def odometry(self, i: int) -> Odometry:
        """Row ``i`` as ``Odometry``."""
        p, v = self.position[i].tolist(), self.velocity[i].tolist()
        return Odometry(
            int(self.ids[i]), int(self.seq[i]), float(self.stamp[i]), tuple(p), tuple(v)
        )

    # ------------------------------------------------------------------ hearing

    def hear(
        self, rows: OdometryRows, now: float, late: np.ndarray, rejected: dict[str, int]
    ) -> tuple[np.ndarray, list[int]]:
        """Take ``rows`` in at ``now`` (own entries already removed), each with its lateness, s;
        refusals counted into ``rejected``. Returns the ids of the entries taken and of those
        new to the table ("joined"), both in row order."""
        n = len(rows)
        if n >= VECTOR_FROM and n == len(self.ids) and (rows.ids == self.ids).all():
            taken = self._hear_all_known(rows, now, late)
            if taken is not None:
                return taken, []
        if n < VECTOR_FROM or len(set(rows.ids.tolist())) != n:
            return self._hear_each(rows, now, late, rejected)
        stamp, seq, ids = rows.stamp, rows.seq, rows.ids
        future = stamp > now + FUTURE_TOLERANCE_S
        stale = ~future & (now - stamp > self.timeout_s)
        at = np.searchsorted(self.ids, ids)
        m = len(self.ids)
        clipped = np.minimum(at, m - 1) if m else at
        known = (at < m) & (self.ids[clipped] == ids) if m else np.zeros(n, bool)
        kseq = np.where(known, self.seq[clipped], 0) if m else np.zeros(n, np.int64)
        kstamp = np.where(known, self.stamp[clipped], 0.0) if m else np.zeros(n)
        newer = known & (seq > kseq)
        loops = np.maximum(0.0, np.rint((stamp - kstamp) / self.loop_period_s))
        jump = ~future & ~stale & newer & (seq - kseq > loops + SEQ_SLACK)
        for reason, mask in (("future", future), ("stale", stale), ("seq_jump", jump)):
            count = int(np.count_nonzero(mask))
            if count:
                rejected[reason] += count
        take = ~(future | stale | jump) & (newer | ~known)
        if not take.any():
            return ids[:0], []
        late_s = np.where(late - self.loop_period_s > 0.0, late, 0.0)
        update = take & known
        if update.any():
            where = at[update]
            self.seq[where] = seq[update]
            self.stamp[where] = stamp[update]
            self.position[where] = rows.position[update]
            self.velocity[where] = rows.velocity[update]
            self.received[where] = now
            self.late[where] = late_s[update]
        joining = take & ~known
        joined: list[int] = []
        if joining.any():
            new = rows.take(joining)
            joined = new.ids.tolist()
            order = np.arange(self._joins, self._joins + len(joined))
            self._joins += len(joined)
            self._insert(new, now, late_s[joining], order)
        return ids[take], joined

    def _hear_all_known(
        self, rows: OdometryRows, now: float, late: np.ndarray
    ) -> np.ndarray | None:
        """``hear`` of a batch of every neighbour in the table, in its order (a realtime UAV's
        usual loop), each entry newer than the known one and none refused: the same
        comparisons as the general pass, the whole columns written. Returns the ids taken,
        or None (something to refuse or to keep: the general pass decides, nothing written)."""
        stamp, seq = rows.stamp, rows.seq
        newer = seq > self.seq
        if not newer.all():
            return None
        loops = np.maximum(0.0, np.rint((stamp - self.stamp) / self.loop_period_s))
        refused = (stamp > now + FUTURE_TOLERANCE_S) | (now - stamp > self.timeout_s)
        refused |= seq - self.seq > loops + SEQ_SLACK
        if refused.any():
            return None
        self.seq[:] = seq
        self.stamp[:] = stamp
        self.position[:] = rows.position
        self.velocity[:] = rows.velocity
        self.received[:] = now
        self.late[:] = np.where(late - self.loop_period_s > 0.0, late, 0.0)
        return rows.ids

    def _insert(self, rows: OdometryRows, now: float, late: np.ndarray, order: np.ndarray) -> None:
        """Add new neighbours (ids not in the table), keeping the rows in id order."""
        ids = np.concatenate([self.ids, rows.ids])
        sort = np.argsort(ids, kind="stable")
        self.ids = ids[sort]
        self.seq = np.concatenate([self.seq, rows.seq])[sort]
        self.stamp = np.concatenate([self.stamp, rows.stamp])[sort]
        self.position = np.concatenate([self.position, rows.position])[sort]
        self.velocity = np.concatenate([self.velocity, rows.velocity])[sort]
        self.received = np.concatenate([self.received, np.full(len(rows), now)])[sort]
        self.late = np.concatenate([self.late, late])[sort]
        self.order = np.concatenate([self.order, order])[sort]
        kept = [self.kept.pop(u, (math.inf, now)) for u in rows.ids.tolist()]
        self.best = np.concatenate([self.best, [b for b, _s in kept]])[sort]
        self.since = np.concatenate([self.since, [s for _b, s in kept]])[sort]
        self._row = {u: i for i, u in enumerate(self.ids.tolist())}

    def _hear_each(
        self, rows: OdometryRows, now: float, late: np.ndarray, rejected: dict[str, int]
    ) -> tuple[np.ndarray, list[int]]:
        """``hear`` entry by entry (a sender twice in a batch, or a small batch)."""
        taken: list[int] = []
        joined: list[int] = []
        dt, timeout = self.loop_period_s, self.timeout_s
        ids, seqs, stamps = rows.ids.tolist(), rows.seq.tolist(), rows.stamp.tolist()
        for i, (uid, seq, stamp) in enumerate(zip(ids, seqs, stamps, strict=True)):
            if stamp > now + FUTURE_TOLERANCE_S:
                rejected["future"] += 1
                continue
            if now - stamp > timeout:
                rejected["stale"] += 1
                continue
            j = self.slot(uid)
            if j >= 0:
                kseq = int(self.seq[j])
                if seq > kseq:
                    loops = round((stamp - float(self.stamp[j])) / dt)
                    if seq - kseq > max(0, loops) + SEQ_SLACK:
                        rejected["seq_jump"] += 1
                        continue
                else:
                    continue
            late_s = float(late[i])
            late_s = late_s if late_s - dt > 0.0 else 0.0
            if j >= 0:
                self.seq[j] = seq
                self.stamp[j] = stamp
                self.position[j] = rows.position[i]
                self.velocity[j] = rows.velocity[i]
                self.received[j] = now
                self.late[j] = late_s
            else:
                self._insert(
                    rows.take(np.array([i])), now, np.array([late_s]), np.array([self._joins])
                )
                self._joins += 1
                joined.append(uid)
            taken.append(uid)
        return np.array(taken, np.int64), joined

    # ------------------------------------------------------------------ forgetting

    def prune(self, now: float) -> list[int]:
        """Forget entries older than the timeout by stamp or by receive time; the ids
        forgotten, in the order they joined."""
        if not len(self.ids):
            return []
        timeout = self.timeout_s
        stale = (now - self.stamp > timeout) | (now - self.received > timeout)
        if not stale.any():
            return []
        lost = self.ids[stale][np.argsort(self.order[stale], kind="stable")].tolist()
        for u, b, s in zip(
            self.ids[stale].tolist(), self.best[stale].tolist(), self.since[stale].tolist(),
            strict=True,
        ):  # fmt: skip
            if b != math.inf:
                self.kept[u] = (b, s)
        keep = ~stale
        self.best, self.since = self.best[keep], self.since[keep]
        self.ids, self.seq, self.stamp = self.ids[keep], self.seq[keep], self.stamp[keep]
        self.position, self.velocity = self.position[keep], self.velocity[keep]
        self.received, self.late, self.order = (
            self.received[keep], self.late[keep], self.order[keep]
        )  # fmt: skip
        self._row = {u: i for i, u in enumerate(self.ids.tolist())}
        return lost

    # ------------------------------------------------------------------ handing out

    def stalled(
        self,
        goal: tuple[float, float, float],
        mine: float,
        now: float,
        progress_m: float,
        patience_s: float,
        behind_m: float,
    ) -> np.ndarray:
        """Per row: a straggler (bool), after renewing its progress record
        (``SwarmAgent._stalled``: the goal distance by ``math.dist`` of the position it
        reported, the same comparisons)."""
        n = len(self.ids)
        d = np.fromiter(map(math.dist, self.position.tolist(), repeat(goal, n)), np.float64, n)
        best = self.best
        renew = (d <= best - progress_m) | (best == math.inf)
        if renew.any():
            self.best = np.where(renew, d, best)
            self.since = np.where(renew, now, self.since)
        return (now - self.since >= patience_s) & (d - mine > behind_m)

    def carried(self, own_position: tuple[float, float, float], own_stamp: float) -> np.ndarray:
        """(M, 3) offsets from ``own_position``: each neighbour's position carried forward at
        its velocity to ``own_stamp`` (``SwarmAgent.neighbours``), same operations."""
        age = own_stamp - self.stamp
        q = self.position
        ahead = age > 0.0
        if ahead.any():
            q = np.where(ahead[:, None], q + self.velocity * age[:, None], q)
        return q - np.asarray(own_position, np.float64)
