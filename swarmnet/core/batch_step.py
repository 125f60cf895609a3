"""Algorithm 1 for N UAVs at once, as array functions: bit for bit ``flocking.swarm_step``.

``swarm_step_batch`` gives every UAV of a batch exactly the floats the scalar
``swarmnet.core.flocking.swarm_step`` gives it (the UAV processes keep the scalar path, cheap
at N = 1; ``tests/property/test_batch_step.py`` proves the two equal bit for bit, a UAV alone
and inside a batch). How the equality is kept:

* every elementwise operation is one the scalar code does, in its order: ``+ - * /``,
  ``sqrt`` (correctly rounded in both), comparisons; Python's ``max(a, b)`` / ``min(a, b)``
  are written ``np.where(b > a, b, a)`` / ``np.where(b < a, b, a)`` (they return the first
  argument on ties, which a signed zero can tell apart from ``np.maximum``);
* sums over neighbours (and over obstacle hits) are sequential: slot k of UAV i is its k-th
  neighbour in ascending id, the scalar order, and ``np.add.accumulate`` along the slot axis
  adds slot by slot. The scalar sums start from ``0.0``, which turns a first ``-0.0`` into
  ``+0.0``; the first slot gets ``+ 0.0`` for that. An empty or masked slot adds ``+0.0``,
  which changes no sum (a sum started at ``+0.0`` is never ``-0.0``);
* the coincident-neighbour direction (cos/sin of an id) comes from
  ``flocking.coincident_direction``, the function the scalar step calls.

Obstacles: the hits (signed distance and outward normal of every obstacle within range) come
from ``obstacle_arrays.within_batch``, the very numbers ``ObstacleField.within`` gives one UAV
(FCL's pair by pair on a default field, the closed forms on arrays on a ``closed_form`` one).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarmnet.core.batch_obstacle import Group, obstacle_force_batch
from swarmnet.core.flocking import Forces, Neighbour, StepResult, coincident_direction
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.obstacle_arrays import BatchHits, within_batch
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3


@dataclass(frozen=True, slots=True)
class NeighbourSlots:
    """K neighbour slots for each of N UAVs (slot-major, so a sum runs along axis 0).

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


def keep_clear_rows(velocity: np.ndarray, slots: NeighbourSlots, clearance: float) -> np.ndarray:
    """``flocking.keep_clear`` per row: the step scaled by the smallest ``allowed / closing``
    over the neighbours it closes on past the clearance (a minimum, so in any order)."""
    if clearance <= 0.0 or slots.valid.shape[0] == 0:
        return velocity
    off = slots.offset
    sq = off * off
    r = np.sqrt(sq[..., 0] + sq[..., 1] + sq[..., 2])
    seen = slots.valid & ~(r < 1e-6)
    vo = velocity * off
    closing = (vo[..., 0] + vo[..., 1] + vo[..., 2]) / np.where(seen, r, 1.0)
    gap = r - clearance
    allowed = np.where(gap < 0.0, 0.0, gap) / 2.0
    binds = seen & (closing > allowed)
    if not binds.any():
        return velocity
    ratio = np.where(binds, allowed / np.where(binds, closing, 1.0), 1.0)
    factor = ratio.min(axis=0, initial=1.0)
    # x * 1.0 is x (signed zeros too): the rows nobody binds come out unchanged.
    return velocity * factor[:, None]


def _separation(
    slots: NeighbourSlots, velocity: np.ndarray, params: SwarmParams, braking: float
) -> np.ndarray:
    """``flocking.separation_force`` for every UAV (contributions per slot, summed in order)."""
    p = params.separation
    d, s = p.distance_m, p.safety_distance_m
    off = slots.offset
    sq = off * off
    r = np.sqrt(sq[..., 0] + sq[..., 1] + sq[..., 2])
    near = slots.valid & (r < d)
    tiny = r < 1e-6
    u = -off / np.where(tiny, 1.0, r)[..., None]
    coincident = near & tiny
    if coincident.any():
        for k, i in zip(*np.nonzero(coincident), strict=True):
            ux, uy = coincident_direction(int(slots.ids[k, i]))
            u[k, i] = (ux, uy, 0.0)
        r = np.where(coincident, 0.0, r)
    magnitude = p.gain * (d - r) / d
    left = r
    if braking != 0.0:  # else r - 0.0 * c * c is r itself (finite c)
        cu = (slots.velocity - velocity) * u
        closing = cu[..., 0] + cu[..., 1] + cu[..., 2]
        left = np.where(closing > 0, r - braking * closing * closing, r)
    safety = p.safety_gain * (s - np.where(left < 0.0, 0.0, left)) / s
    magnitude = np.where(left < s, magnitude + safety, magnitude)
    return seq_sum(np.where(near[..., None], magnitude[..., None] * u, 0.0))


def swarm_step_batch(
    position: np.ndarray,
    velocity: np.ndarray,
    slots: NeighbourSlots,
    field: ObstacleField | None,
    goal: Vec3 | None,
    altitude_limits: tuple[float, float],
    params: SwarmParams,
    sides: Sequence[dict[int, int]],
    hits: BatchHits | None = None,
) -> BatchStep:
    """One iteration of Algorithm 1 for N UAVs: row i is ``swarm_step`` of UAV i, bit for bit.

    ``position`` (N, 3) and ``velocity`` (N, 3, m/loop) from each UAV's own odometry;
    ``slots`` its neighbours; ``sides[i]`` UAV i's kept steer-around sides (``StepResult
    .sides`` of its previous step). ``hits`` may be passed if already computed
    (``within_batch(field, position, max(range_m, lookahead_m))``).
    """
    position = np.asarray(position, dtype=float)
    velocity = np.asarray(velocity, dtype=float)
    n = position.shape[0]
    braking = params.loop_rate_hz**2 / (2.0 * params.braking_mps2)
    separation = _separation(slots, velocity, params, braking)

    valid = slots.valid
    count = np.count_nonzero(valid, axis=0)
    some = count > 0
    per = np.where(some, count, 1).astype(float)
    vsum = seq_sum(np.where(valid[..., None], slots.velocity, 0.0))
    mean = (1.0 / per)[:, None] * vsum  # alignment_force(neighbours, 1.0)
    alignment = np.where(some[:, None], (params.alignment.gain / per)[:, None] * vsum, 0.0)
    group_velocity = np.where(some[:, None], mean, 0.0)
    damped = np.where(some[:, None], mean, velocity)

    use = valid & ~slots.stalled
    c_count = np.count_nonzero(use, axis=0)
    c_some = c_count > 0
    c_sum = seq_sum(np.where(use[..., None], slots.offset, 0.0))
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
            hits = within_batch(field, position, max(o.range_m, o.lookahead_m))
        if hits.width:
            lazy_goal = goal

            def group() -> Group:
                """``flocking.group_of``: centroid, radius, mean velocity, heading, size."""
                size = count + 1
                sxy = seq_sum(np.where(valid[..., None], slots.offset[..., :2], 0.0))
                centroid = position[:, :2] + sxy / size[:, None].astype(float)
                gd = position[:, :2] - centroid
                gd *= gd
                radius = np.sqrt(gd[:, 0] + gd[:, 1])
                if valid.shape[0]:
                    md = (position[:, :2] + slots.offset[..., :2]) - centroid
                    md *= md
                    member = np.where(valid, np.sqrt(md[..., 0] + md[..., 1]), 0.0)
                    radius = np.maximum(radius, member.max(axis=0))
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
    new_velocity = keep_clear_rows(new_velocity, slots, params.separation.clearance_m)
    target = position + new_velocity
    lo, hi = altitude_limits
    tz = target[:, 2]
    z = np.where(lo > tz, lo, tz)
    z = np.where(hi < z, hi, z)
    saturated = z != tz
    target[:, 2] = z
    new_velocity[:, 2] = np.where(saturated, 0.0, new_velocity[:, 2])
    return BatchStep(
        target, new_velocity, separation, alignment, cohesion, obstacle, navigation, chosen
    )
