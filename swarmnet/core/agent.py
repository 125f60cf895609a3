"""One UAV's swarming brain: its neighbour table and the Algorithm-1 decision.

The agent sees only odometry: its own, and what the radio delivered of the others'. It is the
same object in ``swarm sim`` and in a ``swarm uav`` process.

What a neighbour claims is checked against what the receiver knows, because a sender with
valid credentials (a compromised UAV, a faulty radio) can still write anything into its own
frames (docs/security.md). An entry is taken only with a stamp within
``[now - neighbour_timeout_s, now + FUTURE_TOLERANCE_S]`` and a ``seq`` that grows by at most
one per loop of stamp time (plus ``SEQ_SLACK``); it expires ``neighbour_timeout_s`` after its
stamp *or* after it was received, whichever comes first, so a claimed stamp cannot keep it
alive. Refusals are counted by reason in ``rejected``. None of this changes an honest run:
honest stamps are never in the future, ``seq`` counts broadcasts (one per loop), an entry
older than the timeout was pruned before anyone used it, and an entry is received no earlier
than it was stamped, so the stamp always expires it first (``swarm sim`` hashes are
unchanged, ``tests/security/test_receivers.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from swarmnet.core.flocking import StepResult, swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.hearing_rules import FUTURE_TOLERANCE_S, REJECT_REASONS, SEQ_SLACK
from swarmnet.core.kernel_step import KernelStep
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.params import SwarmParams
from swarmnet.core.reach_guard import ReachGuard
from swarmnet.core.staleness import adapt, excess_age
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
        self.received: dict[int, float] = {}
        """When each table entry was taken in (the receiver's ``now``)."""
        self.events: list[NeighbourEvent] = []
        self.sides: dict[int, int] = {}
        self.rejected: dict[str, int] = dict.fromkeys(REJECT_REASONS, 0)
        """Entries refused by the checks of the module docstring, by reason."""
        self.progress: dict[int, tuple[float, float]] = {}
        """Per neighbour: its best goal distance so far and when it got 1 m closer last."""
        self.late: dict[int, float] = {}
        """Table entries that reached the agent more than a loop after the radio's delivery
        time: their lateness, s (``swarmnet.core.staleness``; empty in ``swarm sim``)."""
        self.lag_s = 0.0
        """How far past its loop time this UAV's step starts, s (set by a realtime owner)."""
        self.guard: ReachGuard | None = None
        """Realtime only: shortens or holds a step that could end where another UAV may be
        (``swarmnet.core.reach_guard``); ``None`` in ``swarm sim`` and lockstep."""
        self.kernel: KernelStep | None = None
        """A UAV process: Algorithm 1 through the simulator's kernel built ahead of time
        (``swarmnet.core.kernel_step``, the same bits); ``None``: ``flocking.swarm_step``."""

    def hear(self, odom: Odometry, now: float, late_s: float = 0.0) -> None:
        """Take in one neighbour's odometry (older or duplicate messages are ignored, entries
        that fail the checks of the module docstring are refused and counted).

        ``late_s``: how much later than its radio delivery time the entry came (realtime).
        """
        if odom.uav_id == self.uav_id:
            return
        if self.guard is not None:
            self.guard.note(odom, now)  # also what the table refuses as stale: it bounds too
        reason = self._refusal(odom, now)
        if reason is not None:
            self.rejected[reason] += 1
            return
        known = self.table.get(odom.uav_id)
        if known is not None and odom.seq <= known.seq:
            return
        if known is None:
            self.events.append(NeighbourEvent(now, "joined", self.uav_id, odom.uav_id))
        self.table[odom.uav_id] = odom
        self.received[odom.uav_id] = now
        if excess_age(late_s, self.params.loop_period_s) > 0.0:
            self.late[odom.uav_id] = late_s
        elif self.late:
            self.late.pop(odom.uav_id, None)

    def _refusal(self, odom: Odometry, now: float) -> str | None:
        if odom.stamp > now + FUTURE_TOLERANCE_S:
            return "future"
        if now - odom.stamp > self.params.neighbour_timeout_s:  # the bound ``prune`` applies
            return "stale"
        known = self.table.get(odom.uav_id)
        if known is not None and odom.seq > known.seq:
            loops = round((odom.stamp - known.stamp) / self.params.loop_period_s)
            if odom.seq - known.seq > max(0, loops) + SEQ_SLACK:
                return "seq_jump"
        return None

    def prune(self, now: float) -> None:
        """Forget neighbours whose newest odometry is older than the timeout, by its stamp or
        by when it was received."""
        timeout = self.params.neighbour_timeout_s
        received = self.received
        stale = [
            n
            for n, o in self.table.items()
            if now - o.stamp > timeout or now - received[n] > timeout
        ]
        for nid in stale:
            # Its progress record stays: a straggler at the edge of radio range that drops
            # out and back in must not come back as new, to be waited for all over again.
            del self.table[nid]
            del received[nid]
            self.late.pop(nid, None)
            self.events.append(NeighbourEvent(now, "lost", self.uav_id, nid))

    def neighbours(self, own: Odometry, now: float | None = None) -> list[Neighbour]:
        """Relative localization: their odometry minus mine, velocities in m/loop, by id.

        A neighbour's odometry is as old as the radio made it (delay, lost updates), so its
        position is carried forward to my odometry's time at its own velocity. Without that,
        a radio delay of one loop makes everyone see the others a loop behind, cohesion pulls
        backward, and a swarm needs three times as long to reach its goal.

        With ``now`` (and a goal), each neighbour's progress toward the goal is tracked and
        a straggler is marked ``stalled`` (``_stalled``).
        """
        per_loop = self.params.loop_period_s
        p = own.position
        goal = self.goal
        mine = math.dist(p, goal) if goal is not None else 0.0
        out = []
        for nid, o in sorted(self.table.items()):
            q = o.position
            age = own.stamp - o.stamp
            if age > 0.0:
                v = o.velocity
                q = (q[0] + v[0] * age, q[1] + v[1] * age, q[2] + v[2] * age)
            stalled = False
            if goal is not None and now is not None:
                # Progress is judged on the position it reported, not on the one carried
                # forward: old odometry of a UAV oscillating at a tree, carried forward at
                # its velocity of the moment, jumps by metres and would pass for progress.
                stalled = self._stalled(nid, math.dist(o.position, goal), mine, now)
            out.append(
                Neighbour(
                    nid,
                    (q[0] - p[0], q[1] - p[1], q[2] - p[2]),
                    (o.velocity[0] * per_loop, o.velocity[1] * per_loop, o.velocity[2] * per_loop),
                    stalled,
                )
            )
        return out

    def _stalled(self, nid: int, distance: float, mine: float, now: float) -> bool:
        """Whether neighbour ``nid`` at goal ``distance`` is a straggler not worth waiting for.

        Its progress is its best goal distance so far, renewed when it gets ``progress_m``
        closer than that (so oscillating in place is not progress). It is stalled when it
        has gone ``patience_s`` without progress while more than ``behind_m`` farther from
        the goal than I am: a swarm gathered round the goal, or sliding along a wall side by
        side, has nobody that far behind, and waits for each other as before.
        """
        c = self.params.cohesion
        best, since = self.progress.get(nid, (math.inf, now))
        if distance <= best - c.progress_m or best == math.inf:
            best, since = distance, now
            self.progress[nid] = (best, since)
        return now - since >= c.patience_s and distance - mine > c.behind_m

    def decide(self, own: Odometry, now: float) -> StepResult:
        """Prune stale neighbours, then run one Algorithm-1 step from ``own`` odometry.

        With neighbours' data late or own loops lagging by more than a loop, the step runs
        with a wider separation and a shorter loop distance (``swarmnet.core.staleness``).
        """
        self.prune(now)
        per_loop = self.params.loop_period_s
        neighbours = self.neighbours(own, now)
        params = self.params
        if self.late or self.lag_s > per_loop:
            late = self.late
            params = adapt(
                params,
                ((nb.offset, late[nb.uav_id]) for nb in neighbours if nb.uav_id in late),
                self.lag_s,
            )
        velocity = (
            own.velocity[0] * per_loop,
            own.velocity[1] * per_loop,
            own.velocity[2] * per_loop,
        )
        if self.kernel is not None:
            result = self.kernel.step_neighbours(
                own.position, velocity, neighbours, params, self.sides
            )
        else:
            result = swarm_step(
                own.position,
                velocity,
                neighbours,
                self.field,
                self.goal,
                self.altitude_limits,
                params,
                self.sides,
            )
        return self._kept(result, own.position, now)

    def _kept(self, result: StepResult, position: Vec3, t: float) -> StepResult:
        """The end of every step, however it ran: its obstacle sides kept for the next loop,
        then the reach guard (``_guarded``)."""
        self.sides = result.sides
        if self.guard is not None:
            result = self._guarded(result, position, t)
        return result

    def _guarded(self, result: StepResult, position: Vec3, t: float) -> StepResult:
        """``result`` shortened (or a hold) where the full step could end within reach of
        another UAV's possible positions (``swarmnet.core.reach_guard``)."""
        assert self.guard is not None
        target = result.target
        step = (target[0] - position[0], target[1] - position[1], target[2] - position[2])
        share = self.guard.scale(position, step, t, self.params.loop_period_s)
        if share == 1.0:
            return result
        v = result.velocity
        return replace(
            result,
            target=(
                position[0] + share * step[0],
                position[1] + share * step[1],
                position[2] + share * step[2],
            ),
            velocity=(share * v[0], share * v[1], share * v[2]),
        )
