"""Algorithm 1 for N UAVs at once, as array functions: bit for bit ``flocking.swarm_step``.

``swarm_step_batch`` gives every UAV of a batch exactly the floats the scalar
``swarmnet.core.flocking.swarm_step`` gives it (the UAV processes keep the scalar path, cheap
at N = 1; ``tests/property/test_batch_step.py`` proves the two equal bit for bit, a UAV alone
and inside a batch). How the equality is kept:

* every elementwise operation is one the scalar code does, in its order: ``+ - * /``,
  ``sqrt`` (correctly rounded in both), comparisons; Python's ``max(a, b)`` / ``min(a, b)``
  are written ``np.where(b > a, b, a)`` / ``np.where(b < a, b, a)`` (they return the first
  argument on ties, which a signed zero can tell apart from ``np.maximum``);
* sums over neighbours (and over obstacle hits) are sequential: a UAV's neighbours are its
  rows of ``NeighbourRows`` in ascending id, the scalar order, and ``RowPlan.seq_sum`` adds
  them row after row, vectorized across UAVs (``swarmnet.core.neighbour_rows``). The scalar
  sums start from ``0.0``, which turns a first ``-0.0`` into ``+0.0``; so do these. A masked
  row adds ``+0.0`` or is left out, which changes no sum (a sum started at ``+0.0`` is never
  ``-0.0``): separation sums only the rows within its distance, the rest add nothing;
* the coincident-neighbour direction (cos/sin of an id) comes from
  ``flocking.coincident_direction``, the function the scalar step calls.

Obstacles: the hits (signed distance and outward normal of every obstacle within range) come
from ``batch_obstacle.steering_hits``, the very numbers ``ObstacleField.within`` gives one UAV
(FCL's pair by pair on a default field, the closed forms on arrays on a ``closed_form`` one),
less the hits whose terms are zero (neither within ``range_m`` nor blocking the way), which
change no sum.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarmnet.core.batch_obstacle import Group, obstacle_force_batch, steering_hits
from swarmnet.core.flocking import Forces, StepResult
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.keep_clear_rows import keep_clear_rows
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.neighbour_kernel import coincident_direction
from swarmnet.core.neighbour_rows import NeighbourRows, RowPlan
from swarmnet.core.obstacle_hits import BatchHits
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3


@dataclass(frozen=True, slots=True)
class NeighbourSlots:
    """K neighbour slots for each of N UAVs (slot-major): a way to hand neighbours in that
    ``swarm_step_batch`` turns into ``NeighbourRows`` (the simulator passes rows directly).

    Slot k of UAV i holds its k-th neighbour in ascending id among the valid slots (the order
    ``SwarmAgent.neighbours`` gives); valid slots need not be a prefix. An empty slot has
    ``valid`` False, id -1, and finite (zero) offset and velocity.
    """

    ids: np.ndarray
    """(K, N) int64, -1 where empty."""
    offset: np.ndarray
    """(K, N, 3) float64: the neighbour's position minus mine, carried forward, m."""
    velocity: np.ndarray
    """(K, N, 3) float64: the neighbour's velocity, m/loop."""
    stalled: np.ndarray
    """(K, N) bool: a straggler cohesion no longer waits for (``Neighbour.stalled``)."""
    valid: np.ndarray
    """(K, N) bool."""

    @property
    def size(self) -> int:
        """N, the UAVs of the batch."""
        return int(self.ids.shape[1])

    @classmethod
    def empty(cls, k: int, n: int) -> NeighbourSlots:
        """K empty slots for N UAVs, to fill in place."""
        return cls(
            np.full((k, n), -1, dtype=np.int64),
            np.zeros((k, n, 3)),
            np.zeros((k, n, 3)),
            np.zeros((k, n), dtype=bool),
            np.zeros((k, n), dtype=bool),
        )

    @classmethod
    def from_neighbours(cls, tables: Sequence[Sequence[Neighbour]]) -> NeighbourSlots:
        """The slots of N neighbour lists (each in ascending id, as the scalar step takes)."""
        slots = cls.empty(max((len(t) for t in tables), default=0), len(tables))
        for i, table in enumerate(tables):
            for k, nb in enumerate(table):
                slots.ids[k, i] = nb.uav_id
                slots.offset[k, i] = nb.offset
                slots.velocity[k, i] = nb.velocity
                slots.stalled[k, i] = nb.stalled
                slots.valid[k, i] = True
        return slots


@dataclass(frozen=True, slots=True)
class BatchStep:
    """What one Algorithm-1 step decides for each of N UAVs (``StepResult`` per row)."""

    target: np.ndarray
    """(N, 3) where each UAV flies to, m."""
    velocity: np.ndarray
    """(N, 3) the limited new velocity, m/loop (z zero where the altitude was saturated)."""
    separation: np.ndarray
    alignment: np.ndarray
    cohesion: np.ndarray
    obstacle: np.ndarray
    navigation: np.ndarray
    sides: list[dict[int, int]]
    """Per UAV: steer-around side per blocking obstacle, to pass to the next step."""

    def result(self, i: int) -> StepResult:
        """UAV ``i``'s row as the scalar ``StepResult`` (plain floats)."""

        def v(a: np.ndarray) -> Vec3:
            x, y, z = a[i].tolist()
            return (x, y, z)

        forces = Forces(
            v(self.separation),
            v(self.alignment),
            v(self.cohesion),
            v(self.obstacle),
            v(self.navigation),
        )
        return StepResult(v(self.target), v(self.velocity), forces, self.sides[i])


def seq_sum(parts: np.ndarray) -> np.ndarray:
    """Sum along axis 0 one slot after the other from ``0.0``, as a scalar ``+=`` loop does.

    ``parts`` is modified (its first row gets ``+ 0.0``, turning ``-0.0`` into ``+0.0``).
    """
    if parts.shape[0] == 0:
        return np.zeros(parts.shape[1:])
    parts[0] += 0.0
    return np.add.accumulate(parts, axis=0)[-1]


def limit_rows(a: np.ndarray, max_norm: float) -> np.ndarray:
    """``types.limit`` per row of (N, 3) ``a``: scaled down to ``max_norm`` if longer."""
    sq = a * a
    n = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
    keep = (n <= max_norm) | (n == 0.0)
    factor = max_norm / np.where(keep, 1.0, n)
    return np.where(keep[:, None], a, a * factor[:, None])


def as_rows(slots: NeighbourSlots | NeighbourRows) -> NeighbourRows:
    """The valid slots as rows (per UAV in slot order, i.e. ascending id)."""
    if isinstance(slots, NeighbourRows):
        return slots
    i, k = np.nonzero(slots.valid.T)
    return NeighbourRows(
        i.astype(np.int64),
        slots.ids[k, i],
        slots.offset[k, i],
        slots.velocity[k, i],
        slots.stalled[k, i],
        slots.size,
    )


def _separation(
    rows: NeighbourRows, r: np.ndarray, velocity: np.ndarray, params: SwarmParams, braking: float
) -> np.ndarray:
    """``neighbour_forces.separation_force`` for every UAV. Rows beyond ``distance_m`` (most of
    them) add nothing, so only the near rows are computed and summed, in their order."""
    p = params.separation
    d, s = p.distance_m, p.safety_distance_m
    m = np.flatnonzero(r < d)
    if not len(m):
        return np.zeros((rows.n, 3))
    r = r[m]
    tiny = r < 1e-6
    u = -rows.offset[m] / np.where(tiny, 1.0, r)[:, None]
    if tiny.any():
        for q in np.flatnonzero(tiny).tolist():
            ux, uy = coincident_direction(int(rows.ids[m[q]]))
            u[q] = (ux, uy, 0.0)
        r = np.where(tiny, 0.0, r)
    magnitude = p.gain * (d - r) / d
    left = r
    if braking != 0.0:  # else r - 0.0 * c * c is r itself (finite c)
        cu = (rows.velocity[m] - velocity[rows.owner[m]]) * u
        closing = cu[:, 0] + cu[:, 1] + cu[:, 2]
        left = np.where(closing > 0, r - braking * closing * closing, r)
    safety = p.safety_gain * (s - np.where(left < 0.0, 0.0, left)) / s
    magnitude = np.where(left < s, magnitude + safety, magnitude)
    return RowPlan(rows.owner[m], rows.n).seq_sum(magnitude[:, None] * u)


def swarm_step_batch(
    position: np.ndarray,
    velocity: np.ndarray,
    slots: NeighbourSlots | NeighbourRows,
    field: ObstacleField | None,
    goal: Vec3 | None,
    altitude_limits: tuple[float, float],
    params: SwarmParams,
    sides: Sequence[dict[int, int]],
    hits: BatchHits | None = None,
) -> BatchStep:
    """One iteration of Algorithm 1 for N UAVs: row i is ``swarm_step`` of UAV i, bit for bit.

    ``position`` (N, 3) and ``velocity`` (N, 3, m/loop) from each UAV's own odometry;
    ``slots`` its neighbours (as slots or as rows); ``sides[i]`` UAV i's kept steer-around
    sides (``StepResult.sides`` of its previous step). ``hits`` may be passed if already
    computed (``within_batch(field, position, max(range_m, lookahead_m))``, or
    ``steering_hits``).
    """
    position = np.asarray(position, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    n = position.shape[0]
    rows = as_rows(slots)
    plan = rows.plan
    braking = params.loop_rate_hz**2 / (2.0 * params.braking_mps2)
    lag = params.response_loops
    off = rows.offset
    sq = off * off
    r = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
    separation = _separation(rows, r, velocity, params, braking)
    # One pass of sequential sums side by side: velocities (0:3), cohesion's offsets (3:6)
    # and, if some neighbour is stalled (not in cohesion), the group's offsets (6:8).
    stalled = rows.stalled
    some_stalled = bool(stalled.any())
    parts = np.empty((len(r), 8 if some_stalled else 6))
    parts[:, 0:3] = rows.velocity
    parts[:, 3:6] = off
    if some_stalled:
        parts[:, 6:8] = off[:, :2]
        parts[stalled, 3:6] = 0.0
    sums = plan.seq_sum(parts)
    vsum, c_sum = sums[:, 0:3], sums[:, 3:6]
    sxy = sums[:, 6:8] if some_stalled else c_sum[:, 0:2]

    count = plan.count
    some = count > 0
    per = np.where(some, count, 1).astype(float)
    mean = (1.0 / per)[:, None] * vsum  # alignment_force(neighbours, 1.0)
    alignment = np.where(some[:, None], (params.alignment.gain / per)[:, None] * vsum, 0.0)
    group_velocity = np.where(some[:, None], mean, 0.0)
    damped = np.where(some[:, None], mean, velocity)

    c_count = count - np.bincount(rows.owner[stalled], minlength=n) if some_stalled else count
    c_some = c_count > 0
    k = params.cohesion.gain / np.where(c_some, c_count, 1).astype(float)
    cohesion = np.where(c_some[:, None], limit_rows(k[:, None] * c_sum, params.cohesion.max_m), 0.0)

    nav = params.navigation
    if goal is not None:
        to_goal = np.asarray(goal, dtype=float) - position
        sq = to_goal * to_goal
        dist = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
        at_goal = dist < 1e-9
        factor = nav.gain * (dist - nav.standoff_m) / np.where(at_goal, 1.0, dist)
        pull = np.where(at_goal[:, None], 0.0, limit_rows(to_goal * factor[:, None], nav.max_m))
        navigation = pull - damped * nav.damping
    else:
        to_goal, dist = velocity, np.full(n, math.inf)
        navigation = np.zeros((n, 3))

    obstacle = np.zeros((n, 3))
    chosen: list[dict[int, int]] = [{} for _ in range(n)]
    if field is not None and len(field):
        o = params.obstacle
        if hits is None:
            hits = steering_hits(field, position, to_goal, dist, o)
        if hits.width:
            lazy_goal = goal

            def group() -> Group:
                """``obstacle_steering.group_of``: centroid, radius, mean velocity, heading,
                size."""
                size = count + 1
                centroid = position[:, :2] + sxy / size[:, None].astype(float)
                gd = position[:, :2] - centroid
                gd *= gd
                radius = np.sqrt(gd[:, 0] + gd[:, 1])
                if len(r):
                    md = (position[rows.owner, :2] + off[:, :2]) - centroid[rows.owner]
                    md *= md
                    radius = plan.maximum(np.sqrt(md[:, 0] + md[:, 1]), radius)
                if lazy_goal is not None:
                    heading = np.asarray(lazy_goal[:2], dtype=float) - centroid
                else:
                    heading = group_velocity[:, :2]
                return (centroid, radius, group_velocity, heading, size)

            def strength() -> np.ndarray:
                """The attraction's horizontal size, which the steer-around redirects."""
                attraction = (navigation + cohesion) + alignment
                sa = attraction[:, :2] * attraction[:, :2]
                return np.sqrt(sa[:, 0] + sa[:, 1])

            obstacle, chosen = obstacle_force_batch(
                position,
                velocity,
                to_goal,
                strength,
                dist,
                group,
                hits,
                field.arrays,
                o,
                sides,
                braking,
            )

    steering = ((((separation + alignment) + cohesion) + obstacle) + navigation) - velocity
    new_velocity = limit_rows(velocity + steering, params.loop_distance_m)
    lo, hi = altitude_limits
    rise = (lo - position[:, 2], hi - position[:, 2])  # the vertical step the band leaves
    new_velocity = keep_clear_rows(
        new_velocity, rows, r, params.separation.clearance_m, rise, braking, lag
    )
    target = position + new_velocity
    tz = target[:, 2]
    z = np.where(lo > tz, lo, tz)
    z = np.where(hi < z, hi, z)
    saturated = z != tz
    target[:, 2] = z
    new_velocity[:, 2] = np.where(saturated, 0.0, new_velocity[:, 2])
    return BatchStep(
        target, new_velocity, separation, alignment, cohesion, obstacle, navigation, chosen
    )
