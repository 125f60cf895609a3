"""Many odometry entries as columns: what a radio batch carries, without an object per entry.

A realtime UAV at 64 UAVs takes in 63 entries a loop; as ``Odometry`` objects each cost a
construction in the decoder and a Python call chain in the agent (issue 13). ``OdometryRows``
keeps them as five numpy columns (views of the wire's bytes or copies, float64 and int64 as
on the wire, so nothing is rounded), and ``SwarmAgent.hear_rows`` takes them in at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarmnet.core.types import Odometry


@dataclass(frozen=True, slots=True, eq=False)
class OdometryRows:
    """N odometry entries in their order: column ``i`` of each array is entry ``i``."""

    ids: np.ndarray
    """(N,) int64 sender ids."""
    seq: np.ndarray
    """(N,) int64."""
    stamp: np.ndarray
    """(N,) float64, s."""
    position: np.ndarray
    """(N, 3) float64, m."""
    velocity: np.ndarray
    """(N, 3) float64, m/s."""

    def __len__(self) -> int:
        return len(self.ids)

    @classmethod
    def of(cls, entries: Sequence[Odometry]) -> OdometryRows:
        """The rows of ``entries`` (same values, bit for bit)."""
        n = len(entries)
        ids = np.fromiter((o.uav_id for o in entries), np.int64, n)
        seq = np.fromiter((o.seq for o in entries), np.int64, n)
        stamp = np.fromiter((o.stamp for o in entries), np.float64, n)
        position = np.array([o.position for o in entries], np.float64).reshape(n, 3)
        velocity = np.array([o.velocity for o in entries], np.float64).reshape(n, 3)
        return cls(ids, seq, stamp, position, velocity)

    @classmethod
    def concat(cls, parts: Sequence[OdometryRows]) -> OdometryRows:
        """The rows of ``parts`` one after the other."""
        if len(parts) == 1:
            return parts[0]
        return cls(
            np.concatenate([p.ids for p in parts]),
            np.concatenate([p.seq for p in parts]),
            np.concatenate([p.stamp for p in parts]),
            np.concatenate([p.position for p in parts]),
            np.concatenate([p.velocity for p in parts]),
        )

    def take(self, index: np.ndarray) -> OdometryRows:
        """The rows at ``index`` (an int array or a boolean mask), in its order."""
        return OdometryRows(
            self.ids[index],
            self.seq[index],
            self.stamp[index],
            self.position[index],
            self.velocity[index],
        )

    def odometry(self) -> tuple[Odometry, ...]:
        """The entries as ``Odometry`` objects (the slow path: a hold, lockstep, tests)."""
        return tuple(
            Odometry(i, s, t, tuple(p), tuple(v))
            for i, s, t, p, v in zip(
                self.ids.tolist(),
                self.seq.tolist(),
                self.stamp.tolist(),
                self.position.tolist(),
                self.velocity.tolist(),
                strict=True,
            )
        )
