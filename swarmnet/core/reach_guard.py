"""Safe when overloaded: never step where another UAV may already be.

``swarmnet.core.staleness`` widens and slows Algorithm 1 when its data is late, but it can only
act on the neighbours in the table. On an overloaded host the table empties: at 96 UAV processes
on 2 cores 99 % of the deliveries are older than the 1 s neighbour timeout and the agent refuses
them, so each UAV flew "alone", at whatever speed its own inertia and the goal gave it, into
neighbours it no longer knew of (every one of the 11 colliding pairs of such a run had both
tables empty). This guard closes that hole by mechanism instead of by tuning.

Every UAV keeps, for every other UAV of the swarm, the newest position it knows and when that
was true (its stamp): first the spawn point at ``t = 0`` (every process reads the same scenario),
then each odometry delivered, also the ones too old for the table. Time here is the *loop* time
``t_k = k * dt`` in which the trajectories are judged (a truth of loop k against the others'
loop k); no UAV moves faster than ``speed_mps`` in it, so at the end of my step (``t + dt``) the
other UAV is within

    reach = speed_mps * |t + dt - stamp|

of the position it reported. A step is taken only if its end keeps ``clearance_m`` from that
whole ball, for every other UAV; otherwise a shorter one (``SCALES``) and at last none, a hold
where the UAV is. Then no pair comes closer than ``clearance_m`` (or than it already was): of two
UAVs, the one that moves certifies its new position against every position the other can have
at that moment, and two that hold keep their distance. This holds for any data age, any radio
starvation, a UAV that skipped loops (its vehicle held, speed 0) or one that runs late: old data
only makes the ball larger and the UAV slower, so the swarm gets slower instead of colliding.

A UAV that has gone *silent* while others' news gets through (``SILENT_S``) is kept as standing
where it last was: dead, stopped or out of range, it is not flying at me (a stopped process's
vehicle stands; its skipped loops are held), and its ball would otherwise grow over the whole
swarm. When the radio path is late for everyone, nobody is silent against the others, and
every ball grows.

One exception keeps two UAVs with *fresh* data of each other (``fresh_s``) from holding each
other forever once inside each other's balls: a step that does not come closer to the reported
position of a fresh neighbour is allowed. Fresh data puts the neighbour within a few tenths of a
metre of where it reported, so moving away from that point is moving away from it.

Pure and opt-in: only a realtime owner attaches a guard (``SwarmAgent.guard``); ``swarm sim`` and
lockstep have none, so their trajectories are untouched by construction.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from swarmnet.core.types import Odometry, Vec3

SCALES = (1.0, 0.5, 0.25, 0.0)
"""Shares of Algorithm 1's step tried in turn; 0 is a hold where the UAV is."""
SILENT_S = 2.0
"""A UAV whose newest news is this much older than the newest news of anyone is *silent*, not
late: the radio gets through, but not from it. It is dead, stopped, or out of range; none of
those moves it toward me (a stopped process's vehicle stands, a skipped loop is held), so it
is kept as standing where it last was (one loop of reach) instead of a ball that grows until
it covers the swarm and holds everyone for good (a killed UAV did that to its 4 survivors)."""
FUTURE_TOLERANCE_S = 0.25
"""Stamps further in the future than this are not believed (as ``SwarmAgent``'s check)."""

Near = tuple[float, float, float, float, float, bool]
"""Another UAV a full step could bring inside the clearance: its position x, y, z, how far it
may have moved by the step's end (m), its distance now (m) and whether its data is fresh."""


@dataclass(frozen=True)
class GuardParams:
    """How the guard judges a step."""

    speed_mps: float
    """The fastest any UAV of the swarm moves, m/s of loop time (with a slack for tracking)."""
    clearance_m: float
    """How far a step's end keeps from every position another UAV may have, m (contact
    distance plus the odometry error of both)."""
    fresh_s: float = 0.3
    """Data this young may be moved away from even inside the clearance, s."""

    def __post_init__(self) -> None:
        if not self.speed_mps > 0.0:
            raise ValueError(f"speed_mps: must be > 0, got {self.speed_mps}")
        if not self.clearance_m > 0.0:
            raise ValueError(f"clearance_m: must be > 0, got {self.clearance_m}")
        if not self.fresh_s >= 0.0:
            raise ValueError(f"fresh_s: must be >= 0, got {self.fresh_s}")


class ReachGuard:
    """The newest known position of every other UAV, and the share of a step that is safe.

    Plain Python over lists: a realtime loop calls ``note`` for every delivery and ``scale``
    once, and on an overloaded host every microsecond of a UAV's loop is taken from the radio
    path (numpy's per-call overhead made ``scale`` 70 us for 63 neighbours, this ~20 us).
    """

    def __init__(self, own_id: int, roster: Mapping[int, Vec3], params: GuardParams) -> None:
        """``roster``: every UAV of the swarm with its spawn position (true at ``t = 0``)."""
        self.params = params
        ids = sorted(u for u in roster if u != own_id)
        self._row = {u: i for i, u in enumerate(ids)}
        self.positions: list[Vec3] = [roster[u] for u in ids]
        """Newest known position of each other UAV (in id order), m."""
        self.stamps: list[float] = [0.0] * len(ids)
        """When each of ``positions`` was true (loop time), s."""
        self.newest = 0.0
        """The newest stamp of anyone's news, s (what "silent" is measured against)."""
        self.scaled = 0
        """Steps shortened so far (a hold included)."""
        self.held = 0
        """Steps replaced by a hold so far."""

    def note(self, odom: Odometry, now: float) -> None:
        """Take a delivered odometry as the newest position of its sender, if it is newer.

        Also entries the agent refuses as too old: an old position still bounds where the
        sender can be. Stamps far in the future are not believed (a lying sender would
        otherwise pin a record forever).
        """
        row = self._row.get(odom.uav_id)
        if row is None or odom.stamp > now + FUTURE_TOLERANCE_S:
            return
        self._take(row, odom.stamp, odom.position)

    def _take(self, row: int, stamp: float, position: Vec3) -> None:
        """Keep ``position`` at ``stamp`` as record ``row`` if it is newer than the record."""
        if stamp > self.stamps[row]:
            self.stamps[row] = stamp
            self.positions[row] = position
            if stamp > self.newest:
                self.newest = stamp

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
        near: list[Near] = []
        for (qx, qy, qz), stamp in zip(self.positions, self.stamps, strict=True):
            reach = standing if stamp < silent_before else speed * abs(end - stamp)
            dx, dy, dz = qx - x, qy - y, qz - z
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d - reach < room:
                near.append((qx, qy, qz, reach, d, abs(t - stamp) <= fresh_s))
        if not near:
            return 1.0
        return self._largest_share(position, step, near, clearance)

    def _largest_share(
        self, position: Vec3, step: Vec3, near: list[Near], clearance: float
    ) -> float:
        """The largest of ``SCALES`` of ``step`` whose end keeps ``clearance`` from the reach
        of every ``near`` UAV (a fresh one may also be passed by a step that does not close
        on it); counts a shortened step and a hold. ``near`` is not empty."""
        x, y, z = position
        sx, sy, sz = step
        for share in SCALES[:-1]:
            ex, ey, ez = x + share * sx, y + share * sy, z + share * sz
            for qx, qy, qz, reach, d, fresh in near:
                dx, dy, dz = qx - ex, qy - ey, qz - ez
                after = math.sqrt(dx * dx + dy * dy + dz * dz)
                if after - reach < clearance and not (fresh and after >= d):
                    break
            else:
                if share < 1.0:
                    self.scaled += 1
                return share
        self.scaled += 1
        self.held += 1
        return 0.0
