"""Every UAV's neighbour table as one sparse array: the ``SwarmAgent`` tables of a swarm.

An entry is a (receiver, sender) pair, kept sorted by ``key = receiver * n + rank`` where
``rank`` is the sender's place among the ids in ascending order: a receiver's entries are one
contiguous run, its neighbours in ascending id, the order ``SwarmAgent.neighbours`` sorts
them in. Only pairs that heard each other cost (at 1000 UAVs a table of N x N would be mostly
empty).

Each method does what ``SwarmAgent`` does for one UAV, for all of them at once and with the
same floating-point operations: ``hear`` (the refusal checks, newer ``seq`` only),
``prune`` (by stamp and by receive time), ``neighbours`` (carried forward by age, offsets,
velocities per loop, the stalled tracking of ``SwarmAgent._stalled``). Order matters where
the agent's dicts keep it: "joined" events in the order entries were taken in, "lost"
events in the table's insertion order (``order``).

The progress records behind "stalled" are ``swarmnet.sim.stall_records``; the columns' sorted
merge and row gathers, which know nothing of hearing, ``swarmnet.sim.table_columns``; the
compiled passes of large rounds ``swarmnet.sim.table_kernel``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmnet.core.hearing_rules import FUTURE_TOLERANCE_S, REJECT_REASONS, SEQ_SLACK
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3
from swarmnet.sim import table_kernel
from swarmnet.sim.pair_index import PairIndex
from swarmnet.sim.stall_records import StallRecords
from swarmnet.sim.table_columns import by_receiver, empty_columns, merge_sorted, row_view


@dataclass
class Entries:
    """Entries handed in (``hear``) or handed out (``neighbours``), one row each."""

    receiver: np.ndarray
    """Receiver index (``uav_ids`` order)."""
    sender: np.ndarray
    """Sender rank (place in ascending id order)."""


class NeighbourTables:
    """The neighbour tables of N UAVs (receivers in ``uav_ids`` order)."""

    def __init__(
        self, n: int, params: SwarmParams, goal: Vec3 | None, *, compiled: bool = False
    ) -> None:
        self.n = n
        self.compiled = compiled
        """Whether ``hear`` may run the compiled kernel (``table_kernel``) on large rounds."""
        self.params = params
        self.goal = goal
        self.key = np.zeros(0, np.int64)
        self.stamp = np.zeros(0)
        self.seq = np.zeros(0, np.int64)
        self.position = np.zeros((0, 3))
        self.velocity = np.zeros((0, 3))
        self.goal_distance = np.zeros(0)
        """``math.dist`` of the entry's position to the goal (what ``_stalled`` compares)."""
        self.received = np.zeros(0)
        self.order = np.zeros(0, np.int64)
        """When the entry was inserted (a dict's insertion order, per receiver)."""
        self._inserted = 0
        self.rejected = dict.fromkeys(REJECT_REASONS, 0)
        self._index = PairIndex(n * n)
        self._stall = StallRecords(n * n)
        """Per (receiver, sender) ever seen: best goal distance so far and since when."""
        self._split_for: np.ndarray | None = None
        self._buffers: list[list[np.ndarray]] = [[], []]
        """Two sets of columns the compiled passes write into, in turn (fresh arrays of
        this size cost more in page faults than the pass itself)."""
        self._live = -1
        """Which set holds the table's columns now (-1: neither)."""
        self._split = (np.zeros(0, np.int64), np.zeros(0, np.int64))
        self._pruned: tuple[float, np.ndarray, np.ndarray] | None = None
        """(now, keys, orders) of the entries the compiled hear forgot for ``prune(now)``."""

    def __len__(self) -> int:
        return len(self.key)

    def counts(self) -> np.ndarray:
        """(N,) entries per receiver."""
        return np.bincount(self.split()[0], minlength=self.n)

    def split(self) -> tuple[np.ndarray, np.ndarray]:
        """(receiver index, sender rank) of every entry (computed once per key array)."""
        if self.key is not self._split_for:
            self._split = np.divmod(self.key, self.n)
            self._split_for = self.key
        return self._split

    def hear(
        self,
        receiver: np.ndarray,
        sender: np.ndarray,
        stamp: np.ndarray,
        seq: np.ndarray,
        position: np.ndarray,
        velocity: np.ndarray,
        goal_distance: np.ndarray,
        now: float,
        *,
        then_prune: bool = False,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Take in E deliveries at ``now``, in the order given (per receiver the order of its
        batch); returns (taken-in mask (E,), positions of the entries that joined, in order).
        ``then_prune``: the caller calls ``prune(now)`` next, so the compiled pass may do its
        work (the same table and forgotten entries after both)."""
        e_n = len(receiver)
        accepted = np.zeros(e_n, bool)
        if not e_n:
            return accepted, np.zeros(0, np.int64)
        keys = receiver.astype(np.int64) * self.n + sender
        columns = (stamp, seq, position, velocity, goal_distance)
        idx = np.arange(e_n)
        if e_n == 1 or (keys[1:] > keys[:-1]).all():  # each pair once (the usual case)
            kernels = self._kernels(e_n)
            same = len(self.key) == e_n and bool((self.key == keys).all())
            if kernels is not None and not same:  # (the same pairs: no copy, see below)
                merge = kernels["hear_merge"]
                return self._hear_compiled(merge, keys, columns, now, then_prune)
            ok, new = self._hear_round(keys, columns, idx, now)
            return ok, new
        # One round per repetition of a pair: within a round each pair once, so the checks
        # against "what is known" see the entry the previous round left (as in sequence).
        by_key = np.argsort(keys, kind="stable")
        sorted_keys = keys[by_key]
        first = np.ones(e_n, bool)
        first[1:] = sorted_keys[1:] != sorted_keys[:-1]
        occurrence = np.empty(e_n, np.int64)
        occurrence[by_key] = idx - np.maximum.accumulate(np.where(first, idx, 0))
        joined: list[np.ndarray] = []
        rounds = int(occurrence.max()) + 1
        for r in range(rounds):
            sel = idx if rounds == 1 else np.flatnonzero(occurrence == r)
            ok, new = self._hear_round(keys[sel], tuple(c[sel] for c in columns), sel, now)
            accepted[sel] = ok
            if len(new):
                joined.append(new)
        positions = np.sort(np.concatenate(joined)) if joined else np.zeros(0, np.int64)
        return accepted, positions

    def _kernels(self, more: int) -> dict[str, Any] | None:
        """The compiled table kernels, for a table of this size (None: the numpy passes)."""
        if not self.compiled or len(self.key) + more < table_kernel.KERNEL_MIN_ENTRIES:
            return None
        return table_kernel.kernels()

    def _columns(self) -> tuple[np.ndarray, ...]:
        return (self.key, self.stamp, self.seq, self.position, self.velocity,
                self.goal_distance, self.received, self.order)  # fmt: skip

    def _spare(self, size: int) -> tuple[list[np.ndarray], int]:
        """The set of columns not holding the table, with room for ``size`` entries."""
        which = 1 if self._live == 0 else 0
        if not self._buffers[which] or len(self._buffers[which][0]) < size:
            self._buffers[which] = empty_columns(size + size // 4)
        return self._buffers[which], which

    def _set_columns(self, columns: list[np.ndarray], size: int, which: int) -> None:
        (self.key, self.stamp, self.seq, self.position, self.velocity, self.goal_distance,
         self.received, self.order) = (c[:size] for c in columns)  # fmt: skip
        self._live = which

    def _hear_compiled(
        self,
        merge: Any,
        keys: np.ndarray,
        columns: tuple[np.ndarray, ...],
        now: float,
        prune: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``_hear_round`` of a round with each pair once in ascending key, in one compiled
        pass (``table_kernel.hear_merge``): the same table, refusals and joined entries."""
        p, e = self.params, len(keys)
        out, which = self._spare(len(self.key) + e)
        accepted, joined = np.zeros(e, bool), np.empty(e, np.int64)
        rejected = np.zeros(len(REJECT_REASONS), np.int64)
        m = len(self.key) if prune else 0
        gone_key, gone_order = np.empty(m, np.int64), np.empty(m, np.int64)
        size, n_joined, n_gone = merge(
            *self._columns(), keys, *columns, float(now), FUTURE_TOLERANCE_S,
            p.neighbour_timeout_s, p.loop_period_s, float(SEQ_SLACK), self._inserted,
            *out, accepted, joined, rejected, prune, gone_key, gone_order,
        )  # fmt: skip
        self._set_columns(out, size, which)
        if prune:
            self._pruned = (now, gone_key[:n_gone], gone_order[:n_gone])
        for reason, count in zip(REJECT_REASONS, rejected.tolist(), strict=True):
            self.rejected[reason] += count
        return accepted, joined[:n_joined]

    def _hear_round(
        self,
        keys: np.ndarray,
        columns: tuple[np.ndarray, ...],
        where: np.ndarray,
        now: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        stamp, seq, position, velocity, goal_distance = columns
        m = len(self.key)
        if m == len(keys) and (self.key == keys).all():  # every pair known, in table order
            k_seq = self.seq
            loops = np.rint((stamp - self.stamp) / p.loop_period_s)
            fresh = (
                (stamp <= now + FUTURE_TOLERANCE_S)
                & (now - stamp <= p.neighbour_timeout_s)
                & (seq > k_seq)
                & (seq - k_seq <= np.maximum(0, loops) + SEQ_SLACK)
            )
            if fresh.all():  # every entry newer and passing the checks: all taken in
                self.stamp, self.seq, self.position = stamp, seq, position
                self.velocity, self.goal_distance = velocity, goal_distance
                self.received = np.full(m, now)
                return fresh, np.zeros(0, np.int64)
            at = clipped = np.arange(m)
            known = np.ones(m, bool)
        else:
            at, known = self._index.find(self.key, keys)
            clipped = np.minimum(at, max(m - 1, 0))
        future = stamp > now + FUTURE_TOLERANCE_S
        stale = ~future & (now - stamp > p.neighbour_timeout_s)
        refused = future | stale
        if m:
            k_seq = self.seq[clipped]
            newer = known & (seq > k_seq)
            loops = np.rint((stamp - self.stamp[clipped]) / p.loop_period_s)
            jump = ~refused & newer & (seq - k_seq > np.maximum(0, loops) + SEQ_SLACK)
            refused |= jump
            self.rejected["seq_jump"] += int(jump.sum())
        else:
            newer = known
        self.rejected["future"] += int(future.sum())
        self.rejected["stale"] += int(stale.sum())
        take = ~refused & (newer | ~known)
        insert = take & ~known
        new_at = where[insert] if insert.any() else np.zeros(0, np.int64)
        if take.all() and len(new_at) and (len(keys) < 2 or bool((keys[1:] > keys[:-1]).all())):
            merged = merge_sorted(self._columns(), keys, at, known, columns, where, now,
                                  self._inserted)  # fmt: skip
            (self.key, self.stamp, self.seq, self.position, self.velocity, self.goal_distance,
             self.received, self.order) = merged  # fmt: skip
            return take, new_at
        update = take & known
        if update.any():
            rows = at[update]
            self.stamp[rows] = stamp[update]
            self.seq[rows] = seq[update]
            self.position[rows] = position[update]
            self.velocity[rows] = velocity[update]
            self.goal_distance[rows] = goal_distance[update]
            self.received[rows] = now
        if len(new_at):
            order = np.argsort(keys[insert], kind="stable")
            sel = np.flatnonzero(insert)[order]
            slot = at[sel]
            self.key = np.insert(self.key, slot, keys[sel])
            self.stamp = np.insert(self.stamp, slot, stamp[sel])
            self.seq = np.insert(self.seq, slot, seq[sel])
            self.position = np.insert(self.position, slot, position[sel], axis=0)
            self.velocity = np.insert(self.velocity, slot, velocity[sel], axis=0)
            self.goal_distance = np.insert(self.goal_distance, slot, goal_distance[sel])
            self.received = np.insert(self.received, slot, now)
            self.order = np.insert(self.order, slot, self._inserted + where[sel])
        return take, new_at

    def end_hearing(self, entries: int) -> None:
        """After a tick's ``hear`` calls over ``entries`` positions: later inserts come after."""
        self._inserted += entries

    def prune(self, now: float) -> Entries:
        """Forget entries older than the timeout (by stamp or by receive time); returns the
        forgotten pairs, per receiver in insertion order (receivers in ascending index)."""
        pruned, self._pruned = self._pruned, None
        if pruned is not None and pruned[0] == now:  # done by the compiled hear
            if not len(pruned[1]):
                return Entries(pruned[1], pruned[2])
            return Entries(*by_receiver(pruned[1], pruned[2], self.n))
        timeout = self.params.neighbour_timeout_s
        stale = (now - self.stamp > timeout) | (now - self.received > timeout)
        if not stale.any():
            return Entries(np.zeros(0, np.int64), np.zeros(0, np.int64))
        gone_key, gone_order = self.key[stale], self.order[stale]
        keep = np.flatnonzero(~stale)

        def kept(column: np.ndarray) -> np.ndarray:
            return row_view(column).take(keep).view(column.dtype).reshape(-1, *column.shape[1:])

        self.key, self.stamp, self.seq = kept(self.key), kept(self.stamp), kept(self.seq)
        self.position, self.velocity = kept(self.position), kept(self.velocity)
        self.goal_distance = kept(self.goal_distance)
        self.received, self.order = kept(self.received), kept(self.order)
        return Entries(*by_receiver(gone_key, gone_order, self.n))

    def neighbours(
        self, own_position: np.ndarray, own_goal_distance: np.ndarray, own_stamp: float, now: float
    ) -> tuple[Entries, np.ndarray, np.ndarray, np.ndarray]:
        """Every entry as ``SwarmAgent.neighbours`` localizes it for its receiver, whose own
        odometry is at ``own_position`` (N, 3) stamped ``own_stamp``, ``own_goal_distance``
        (N,) from the goal: (entries, offsets (M, 3), velocities in m/loop (M, 3), stalled
        (M,)). Updates the progress records."""
        if self.compiled and (self.goal is None or self._stall.dense):
            kernels = table_kernel.kernels()
            if kernels is not None:
                return self._neighbours_compiled(
                    kernels["neighbours_pass"], own_position, own_goal_distance, own_stamp, now
                )
        receiver, sender = self.split()
        entries = Entries(receiver, sender)
        offset = self.position - own_position.take(receiver, axis=0)
        age = own_stamp - self.stamp
        ahead = np.flatnonzero(age > 0.0)
        if len(ahead):  # carried forward (only the entries not heard this loop, usually)
            q = self.position[ahead] + self.velocity[ahead] * age[ahead, None]
            offset[ahead] = q - own_position[receiver[ahead]]
        velocity = self.velocity * self.params.loop_period_s
        stalled = np.zeros(len(receiver), bool)
        if self.goal is not None:
            mine = own_goal_distance.take(receiver)
            stalled = self._stall.stalled(
                self.key, self.goal_distance, mine, now, self.params.cohesion
            )
        return entries, offset, velocity, stalled

    def _neighbours_compiled(
        self,
        kernel: Any,
        own_position: np.ndarray,
        own_goal_distance: np.ndarray,
        own_stamp: float,
        now: float,
    ) -> tuple[Entries, np.ndarray, np.ndarray, np.ndarray]:
        """``neighbours`` in one compiled pass (``table_kernel.neighbours_pass``): the same
        entries, offsets, velocities, stalled flags and progress records."""
        m, c, records = len(self.key), self.params.cohesion, self._stall
        records.room_for(m)
        receiver, sender = np.empty(m, np.int64), np.empty(m, np.int64)
        offset, velocity, stalled = np.empty((m, 3)), np.empty((m, 3)), np.empty(m, bool)
        records.index.size = kernel(
            self.key, self.position, self.velocity, self.stamp, self.goal_distance, self.n,
            np.ascontiguousarray(own_position), np.ascontiguousarray(own_goal_distance),
            float(own_stamp), float(now), self.params.loop_period_s, self.goal is not None,
            records.index.map, records.best, records.since, records.index.size,
            c.progress_m, c.patience_s, c.behind_m, receiver, sender, offset, velocity, stalled,
        )  # fmt: skip
        records.moved_on()
        self._split, self._split_for = (receiver, sender), self.key
        return Entries(receiver, sender), offset, velocity, stalled
