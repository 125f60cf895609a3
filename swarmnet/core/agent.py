"""One UAV's swarming brain: its neighbour table and the Algorithm-1 decision.

The agent sees only odometry: its own, and what the radio delivered of the others'. It is the
same object in ``swarm sim`` and in a ``swarm uav`` process.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarmnet.core.flocking import Neighbour, StepResult, swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Odometry, Vec3


@dataclass(frozen=True, slots=True)
class NeighbourEvent:
    """A change of the neighbour table: ``kind`` is ``"joined"`` or ``"lost"``."""

    t: float
    kind: str
    uav_id: int
    neighbour_id: int


class SwarmAgent:
    """Neighbour table (newest odometry per neighbour) plus Algorithm 1."""

    def __init__(
        self,
        uav_id: int,
        params: SwarmParams,
        field: ObstacleField | None,
        goal: Vec3 | None,
        altitude_limits: tuple[float, float],
    ) -> None:
        self.uav_id = uav_id
        self.params = params
        self.field = field
        self.goal = goal
        self.altitude_limits = altitude_limits
        self.table: dict[int, Odometry] = {}
        self.events: list[NeighbourEvent] = []
        self.sides: dict[int, int] = {}

    def hear(self, odom: Odometry, now: float) -> None:
        """Take in one neighbour's odometry (older or duplicate messages are ignored)."""
        if odom.uav_id == self.uav_id:
            return
        known = self.table.get(odom.uav_id)
        if known is not None and odom.seq <= known.seq:
            return
        if known is None:
            self.events.append(NeighbourEvent(now, "joined", self.uav_id, odom.uav_id))
        self.table[odom.uav_id] = odom

    def prune(self, now: float) -> None:
        """Forget neighbours whose newest odometry is older than the timeout."""
        timeout = self.params.neighbour_timeout_s
        for nid in [n for n, o in self.table.items() if now - o.stamp > timeout]:
            del self.table[nid]
            self.events.append(NeighbourEvent(now, "lost", self.uav_id, nid))

    def neighbours(self, own: Odometry) -> list[Neighbour]:
        """Relative localization: their odometry minus mine, velocities in m/loop, by id.

        A neighbour's odometry is as old as the radio made it (delay, lost updates), so its
        position is carried forward to my odometry's time at its own velocity. Without that,
        a radio delay of one loop makes everyone see the others a loop behind, cohesion pulls
        backward, and a swarm needs three times as long to reach its goal.
        """
        per_loop = self.params.loop_period_s
        p = own.position
        out = []
        for nid, o in sorted(self.table.items()):
            q = o.position
            age = own.stamp - o.stamp
            if age > 0.0:
                v = o.velocity
                q = (q[0] + v[0] * age, q[1] + v[1] * age, q[2] + v[2] * age)
            out.append(
                Neighbour(
                    nid,
                    (q[0] - p[0], q[1] - p[1], q[2] - p[2]),
                    (o.velocity[0] * per_loop, o.velocity[1] * per_loop, o.velocity[2] * per_loop),
                )
            )
        return out

    def decide(self, own: Odometry, now: float) -> StepResult:
        """Prune stale neighbours, then run one Algorithm-1 step from ``own`` odometry."""
        self.prune(now)
        per_loop = self.params.loop_period_s
        velocity = (
            own.velocity[0] * per_loop,
            own.velocity[1] * per_loop,
            own.velocity[2] * per_loop,
        )
        result = swarm_step(
            own.position,
            velocity,
            self.neighbours(own),
            self.field,
            self.goal,
            self.altitude_limits,
            self.params,
            self.sides,
        )
        self.sides = result.sides
        return result
