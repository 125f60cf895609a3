"""``obstacle_steering.obstacle_force`` for N UAVs at once, bit for bit (see ``batch_step``).

Per UAV the hits come nearest first (``BatchHits``); hit h adds its repulsion, then its
steer-around term, and the sum runs hit by hit in that order, as the scalar loop does. The
side kept for a still-blocking obstacle is looked up in each UAV's ``sides`` dict (Python,
only for the blocked pairs, which are few); new sides are chosen by the scalar rules written
on arrays.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from swarmnet.core.geometry import ObstacleField
from swarmnet.core.obstacle_arrays import ObstacleArrays, candidate_pairs
from swarmnet.core.obstacle_hits import (
    NO_HITS,
    BatchHits,
    estimate,
    fcl_floor,
    query_pairs,
    ranked_hits,
    within_batch,
)
from swarmnet.core.params import ObstacleParams

Group = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""``obstacle_steering.Group`` of N UAVs: centroid (N, 2), horizontal radius (N,), neighbours' mean
velocity (N, 3), heading (N, 2), members (N,)."""


def ray_blocked_batch(
    arrays: ObstacleArrays,
    index: np.ndarray,
    origin: np.ndarray,
    direction: np.ndarray,
    length: np.ndarray,
    clearance: float,
) -> np.ndarray:
    """``geometry.ray_blocked`` for M (origin, unit horizontal direction, length, obstacle)."""
    z = origin[:, 2]
    inz = (arrays.z_lo[index] - clearance <= z) & (z <= arrays.z_hi[index] + clearance)
    dx, dy = direction[:, 0], direction[:, 1]
    cx, cy = arrays.centre[index, 0], arrays.centre[index, 1]
    has_cylinders, has_boxes = arrays.kinds
    if has_cylinders:
        # The ray against the circle grown by the clearance.
        rx, ry = cx - origin[:, 0], cy - origin[:, 1]
        radius = arrays.radius[index] + clearance
        along = rx * dx + ry * dy
        lateral_sq = (rx * rx + ry * ry) - along * along
        rr = radius * radius
        meets = ~(lateral_sq > rr)
        half_chord = np.sqrt(np.where(meets, rr - lateral_sq, 0.0))
        cylinder = meets & (along + half_chord > 0.0) & (along - half_chord < length)
        if not has_boxes:
            return inz & cylinder
    # The slab test against the grown rectangle, x then y.
    t_enter, t_exit = np.zeros(len(index)), length
    fail = np.zeros(len(index), dtype=bool)
    for o, d, c, half in (
        (origin[:, 0], dx, cx, arrays.half[index, 0] + clearance),
        (origin[:, 1], dy, cy, arrays.half[index, 1] + clearance),
    ):
        parallel = np.abs(d) < 1e-12
        fail |= parallel & (np.abs(o - c) > half)
        sd = np.where(parallel, 1.0, d)
        t1, t2 = (c - half - o) / sd, (c + half - o) / sd
        swap = t1 > t2
        t1, t2 = np.where(swap, t2, t1), np.where(swap, t1, t2)
        t_enter = np.where(parallel | ~(t1 > t_enter), t_enter, t1)
        t_exit = np.where(parallel | ~(t2 < t_exit), t_exit, t2)
        fail |= ~parallel & (t_enter > t_exit)
    if not has_cylinders:
        return inz & ~fail
    return inz & np.where(arrays.cylinder[index], cylinder, ~fail)


def steering_hits(
    field: ObstacleField,
    position: np.ndarray,
    heading: np.ndarray,
    reach: np.ndarray,
    params: ObstacleParams,
) -> BatchHits:
    """The hits of ``within_batch(field, position, max(range_m, lookahead_m))`` that
    ``obstacle_force_batch`` (same ``heading``, ``reach``, ``params``) can feel, with FCL's
    numbers: the same force and sides, bit for bit, at a fraction of the FCL calls.

    A hit adds a repulsion only if nearer than ``range_m`` and a steer-around only if it
    blocks the way ahead (``ray_blocked_batch``, a closed form that needs no distance); any
    other hit adds exactly ``+0.0`` or ``-0.0`` to its UAV's sums, which changes no sum
    (``_sum`` starts at ``+0.0``), and is left out. So FCL is asked only about the pairs whose
    closed-form floor (``fcl_floor``: FCL never measures below it) is under ``range_m``, and
    about the blocking ones under ``max(range_m, lookahead_m)``; the hits kept keep their
    order among themselves (nearest first, index order on ties). At forest9_3d's 9 UAVs
    about 1 pair in 5 within range is felt. A ``closed_form`` field costs no FCL call: all
    its hits, as ``within_batch``.
    """
    max_range = max(params.range_m, params.lookahead_m)
    arrays = field.arrays
    if field.closed_form or arrays.size == 0 or position.shape[0] == 0:
        return within_batch(field, position, max_range)
    ui, j, gap2 = candidate_pairs(arrays, position, max_range)
    close = np.flatnonzero(gap2 < max_range * max_range)
    if close.size == 0:
        return NO_HITS
    ui, j = ui[close], j[close]
    p = position[ui]
    floor = fcl_floor(estimate(arrays, p, j))
    ask = floor < params.range_m
    if params.tangential_gain != 0.0:
        h, h_ok = _unit2(heading, _ZERO2)
        look = params.lookahead_m
        length = np.where(reach < look, reach, look)
        maybe = np.flatnonzero(~ask & (floor < max_range) & h_ok[ui])
        if maybe.size:
            um = ui[maybe]
            blocked = ray_blocked_batch(
                arrays, j[maybe], p[maybe], h[um], length[um], params.safety_distance_m
            )
            ask[maybe[blocked]] = True
    at = np.flatnonzero(ask)
    if at.size == 0:
        return NO_HITS
    d, normal = query_pairs(field, p[at], j[at])
    return ranked_hits(ui[at], j[at], d, normal, max_range)


def _unit2(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``obstacle_steering._horizontal_unit`` of rows of ``v`` (x, y), ``fallback`` where too short;
    also whether it was long enough."""
    sq = v[:, :2] * v[:, :2]
    n = np.sqrt(sq[:, 0] + sq[:, 1])
    ok = ~(n < 1e-6)
    return np.where(ok[:, None], v[:, :2] / np.where(ok, n, 1.0)[:, None], fallback), ok


def obstacle_force_batch(
    position: np.ndarray,
    velocity: np.ndarray,
    heading: np.ndarray,
    strength: Callable[[], np.ndarray],
    reach: np.ndarray,
    group: Callable[[], Group],
    hits: BatchHits,
    arrays: ObstacleArrays,
    params: ObstacleParams,
    sides: Sequence[Mapping[int, int]],
    braking: float,
) -> tuple[np.ndarray, list[dict[int, int]]]:
    """Obstacle force (N, 3) and the sides chosen, row i as ``obstacle_force`` of UAV i.

    ``heading`` (N, 3) and ``reach`` (N,) as the scalar arguments; ``strength`` (N,) and
    ``group`` (see ``Group``) are called only if some hit blocks (``group`` only if some
    blocking obstacle has no kept side yet): most loops need neither.
    """
    n = position.shape[0]
    r, s = params.range_m, params.safety_distance_m
    ui, rank, d, nrm = hits.uav, hits.rank, hits.distance, hits.normal
    # parts[2h] holds each UAV's repulsion from its hit h, parts[2h + 1] the steer-around.
    parts = np.zeros((2 * hits.width, n, 3))
    near = d < r
    if near.any():
        ramp = (r - d) / r
        ramp = np.where(ramp > 1.5, 1.5, ramp)
        push = params.gain * ramp * ramp
        left = d
        if braking != 0.0:  # else d - 0.0 * a * a is d itself (finite a)
            vn = velocity[ui] * nrm
            approach = -(vn[:, 0] + vn[:, 1] + vn[:, 2])
            left = np.where(approach > 0, d - braking * approach * approach, d)
        safety = params.safety_gain * (s - np.where(left < 0.0, 0.0, left)) / s
        push = np.where(left < s, push + safety, push)
        parts[2 * rank, ui] = np.where(near[:, None], push[:, None] * nrm, 0.0)
    chosen: list[dict[int, int]] = [{} for _ in range(n)]
    if params.tangential_gain == 0.0:
        return _sum(parts), chosen
    h, h_ok = _unit2(heading, _ZERO2)
    look = params.lookahead_m
    length = np.where(reach < look, reach, look)
    # Only hits that block the way ahead steer: the ray test first, on the pairs with a heading.
    m = np.flatnonzero(h_ok[ui])
    if m.size == 0:
        return _sum(parts), chosen
    um, j = ui[m], hits.index[m]
    hu = h[um]
    m = m[ray_blocked_batch(arrays, j, position[um], hu, length[um], s)]
    if m.size == 0:
        return _sum(parts), chosen
    um, j = ui[m], hits.index[m]
    hu = h[um]
    # The side kept for an obstacle still blocking; a new one only where there is none
    # (the group's arrays are then computed, for all blocked pairs at once).
    kept = [
        sides[i].get(k) if sides[i] else None for i, k in zip(um.tolist(), j.tolist(), strict=True)
    ]
    if None in kept:
        side = _new_sides(position[um], hu, j, um, group(), arrays, params)
        for q, k_side in enumerate(kept):
            if k_side is not None:
                side[q] = k_side
    else:
        side = np.array(kept)
    for i, k, k_side in zip(um.tolist(), j.tolist(), side.tolist(), strict=True):
        chosen[i][k] = k_side
    t, _ = _unit2(nrm[m], -hu)
    left_side = side > 0
    clip = (look - d[m]) / look
    clip = np.where(clip < 0.0, 0.0, clip)
    clip = np.where(clip > 1.0, 1.0, clip)
    k_t = params.tangential_gain * strength()[um] * clip
    steer = parts[2 * rank[m] + 1, um]
    steer[:, 0] = k_t * np.where(left_side, t[:, 1], -t[:, 1])
    steer[:, 1] = k_t * np.where(left_side, -t[:, 0], t[:, 0])
    parts[2 * rank[m] + 1, um] = steer
    return _sum(parts), chosen


_ZERO2 = np.zeros(2)


def _new_sides(
    position: np.ndarray,
    hu: np.ndarray,
    j: np.ndarray,
    um: np.ndarray,
    group: Group,
    arrays: ObstacleArrays,
    params: ObstacleParams,
) -> np.ndarray:
    """The side (+1 / -1) ``obstacle_force`` chooses for blocking pairs without a kept one."""
    centroid, g_radius, g_velocity, g_heading, g_size = group
    centre = arrays.centre[j]
    g, _ = _unit2(g_heading[um], hu)
    gx, gy = -g[:, 1], g[:, 0]  # the group's sideways direction
    half = arrays.radius[j]
    if arrays.kinds[1]:
        size = arrays.box_size[j]
        box_half = np.abs(gx) * size[:, 0] / 2 + np.abs(gy) * size[:, 1] / 2
        half = np.where(arrays.cylinder[j], half, box_half)
    wide = (g_size[um] > 1) & (half > g_radius[um])
    gv = g_velocity[um]
    drift = gv[:, 0] * gx + gv[:, 1] * gy
    cen = centroid[um] - centre
    group_side = np.where(cen[:, 0] * gx + cen[:, 1] * gy < -params.tie_band_m, -1, 1)
    follow = np.where(np.abs(drift) > params.follow_speed_m, np.where(drift > 0, 1, -1), group_side)
    own = position[:, :2] - centre
    own_side = np.where(own[:, 0] * -hu[:, 1] + own[:, 1] * hu[:, 0] >= 0, 1, -1)
    return np.where(wide, follow, own_side)


def _sum(parts: np.ndarray) -> np.ndarray:
    """Hit by hit from 0.0 (``batch_step.seq_sum``, repeated here to keep imports one-way)."""
    if parts.shape[0] == 0:
        return np.zeros(parts.shape[1:])
    parts[0] += 0.0
    return np.add.accumulate(parts, axis=0)[-1]
