"""Every (receiver, sender) pair's progress toward the goal: ``SwarmAgent._stalled`` for a
whole swarm's neighbour tables.

A record per pair ever seen (numbered in order of first sight by ``ProgressIndex``): the best
goal distance the sender was heard at and since when. A sender that has made no progress for
``cohesion.patience_s`` and is farther from the goal than its receiver by ``cohesion.behind_m``
is stalled for that receiver, and cohesion stops waiting for it. The records are kept when an
entry is pruned (as the agent keeps its dict), so a pair heard again resumes its record.

``NeighbourTables.neighbours`` asks :meth:`StallRecords.stalled` on the numpy path; its
compiled pass (``table_kernel.neighbours_pass``) steps the same arrays (``index.map``,
``best``, ``since``) in place, with :meth:`StallRecords.room_for` beforehand.
"""

from __future__ import annotations

import numpy as np

from swarmnet.core.params import CohesionParams
from swarmnet.sim.pair_index import ProgressIndex


class StallRecords:
    """The progress records of the pairs of an N-UAV table (keys ``receiver * n + rank``)."""

    def __init__(self, pairs: int) -> None:
        self.index = ProgressIndex(pairs)
        self.best = np.zeros(0)
        """Per record: the best goal distance so far (``inf``: none yet)."""
        self.since = np.zeros(0)
        """Per record: when ``best`` last improved by ``cohesion.progress_m``."""
        self._for: np.ndarray | None = None
        """The key array ``_at`` (its rows' records) was found for."""
        self._at = np.zeros(0, np.int64)

    @property
    def dense(self) -> bool:
        """Whether the records are found through a dense map (what the compiled pass needs)."""
        return self.index.dense

    def room_for(self, entries: int) -> None:
        """Room for a new record per entry (the compiled pass adds them in place)."""
        grown = self.index.size + entries
        if grown > len(self.best):
            more = np.zeros(max(grown, 2 * len(self.best)) - len(self.best))
            self.best = np.concatenate([self.best, more])
            self.since = np.concatenate([self.since, more])

    def moved_on(self) -> None:
        """The compiled pass stepped the records: the numpy path's cache may be stale."""
        self._for = None

    def stalled(
        self,
        keys: np.ndarray,
        distance: np.ndarray,
        mine: np.ndarray,
        now: float,
        c: CohesionParams,
    ) -> np.ndarray:
        """Per entry (pair ``keys``, heard at goal ``distance``, its receiver at ``mine``):
        stalled at ``now``, after renewing the records that made progress."""
        if keys is self._for:  # the same pairs as last loop (inserts and prunes copy)
            at = self._at
        else:
            at, new = self.index.records(keys)
            size = self.index.size
            if size > len(self.best):  # new records: no best yet, waiting from now
                grown = max(size, 2 * len(self.best))
                self.best = np.concatenate([self.best, np.zeros(grown - len(self.best))])
                self.since = np.concatenate([self.since, np.zeros(grown - len(self.since))])
            if new.any():
                self.best[at[new]] = np.inf
                self.since[at[new]] = now
            self._for, self._at = keys, at
        best, since = self.best[at], self.since[at]
        renew = (distance <= best - c.progress_m) | (best == np.inf)
        if renew.any():
            since = np.where(renew, now, since)
            changed = at[renew]  # only these records change
            self.best[changed] = distance[renew]
            self.since[changed] = now
        return (now - since >= c.patience_s) & (distance - mine > c.behind_m)
