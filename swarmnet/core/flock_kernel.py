"""Algorithm 1 for one UAV as plain functions of floats and index-able sequences.

The twin of ``swarmnet.core.flocking.swarm_step`` (what every UAV process runs): the same
floating-point operations in the same order, so the same bits
(``tests/property/test_flock_kernel.py`` compares the two, and ``batch_step``, on every
world's states along real runs and on random states). ``swarm sim`` runs these functions
compiled by numba (``swarmnet.sim.flock_compiled``, one call for every UAV of a loop); they
also run interpreted, on Python lists or numpy arrays, which is how the tests check the
compiled code against its own source.

Written for both executions at once, as ``flight_kernel`` is: numbers, tuples and flat
sequences only (no objects, dicts or None); ``min``/``max`` spelled as the comparisons
Python's builtins make (``max(a, b)`` is ``a`` unless ``b > a``, ``min(a, b)`` is ``a``
unless ``b < a``: their signed-zero and NaN choices); every sum from ``0.0``, neighbour by
neighbour in the order given (ascending id), hit by hit nearest first. ``x ** 2`` appears
nowhere (the braking factor comes in computed).

Inputs, for one UAV:

* its neighbours are rows ``lo <= k < hi`` of ``ids`` (ids), ``off`` and ``vel`` (flat: row
  k's x, y, z at ``3 k``, ``3 k + 1``, ``3 k + 2``; offset is neighbour minus me, m;
  velocity m/loop) and ``stalled``;
* its obstacle hits (``ObstacleField.within``, nearest first; those adding nothing may be
  left out) are rows ``h_lo <= m < h_hi`` of ``hit_index``, ``hit_dist`` and ``hit_normal``
  (flat, 3 per row); obstacle ``j`` is ``OBSTACLE_WIDTH`` floats of ``obs`` from
  ``OBSTACLE_WIDTH * j`` (``obstacle_kernel.obstacle_row``);
* the sides kept from its previous step are rows ``s_lo <= q < s_hi`` of ``kept_obstacle``
  and ``kept_side``; the side chosen for hit m is written into ``chosen[m]`` (0: none);
* ``kp``: the constants of :func:`constants`.

The neighbours' terms are in ``swarmnet.core.neighbour_kernel`` (twins of
``neighbour_forces``), the obstacles' in ``swarmnet.core.obstacle_kernel`` (twins of
``obstacle_steering``); this module adds them up as ``flocking.swarm_step`` does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from swarmnet.core.neighbour_kernel import (
    Floats,
    alignment,
    cohesion,
    keep_clear,
    limit3,
    separation,
)
from swarmnet.core.obstacle_kernel import obstacle
from swarmnet.core.params import SwarmParams

OUT_WIDTH = 21
"""Floats of one UAV's result of :func:`swarm_step` (target, velocity, the five forces)."""


def constants(params: SwarmParams, altitude_limits: tuple[float, float]) -> Floats:
    """The step's parameters as one tuple of floats (``kp``)."""
    sp, c, n, o = params.separation, params.cohesion, params.navigation, params.obstacle
    # Braking distance per (m/loop)^2 of closing speed: v^2 / (2 a), in loop units.
    braking = params.loop_rate_hz**2 / (2.0 * params.braking_mps2)  # 0 when inf
    lo, hi = altitude_limits
    values = (
        sp.distance_m, sp.safety_distance_m, sp.gain, sp.safety_gain, sp.clearance_m,
        c.gain, c.max_m, params.alignment.gain,
        n.gain, n.standoff_m, n.max_m, n.damping,
        o.range_m, o.safety_distance_m, o.gain, o.safety_gain, o.tangential_gain,
        o.lookahead_m, o.follow_speed_m, o.tie_band_m,
        params.loop_distance_m, braking, lo, hi, params.response_loops,
    )  # fmt: skip
    # All floats (a parameter written as an integer is the same number; one type to compile).
    return tuple(float(v) for v in values)


def swarm_step(
    px: float, py: float, pz: float, vx: float, vy: float, vz: float,
    lo: int, hi: int, ids: Any, off: Any, vel: Any, stalled: Any,
    h_lo: int, h_hi: int, hit_index: Any, hit_dist: Any, hit_normal: Any, obs: Any,
    s_lo: int, s_hi: int, kept_obstacle: Any, kept_side: Any, chosen: Any,
    has_goal: bool, gx: float, gy: float, gz: float, kp: Floats,
) -> Floats:  # fmt: skip
    """``flocking.swarm_step`` of one UAV: (target x, y, z, velocity x, y, z, then the
    forces separation, alignment, cohesion, obstacle, navigation, x, y, z each)."""
    sep = separation(lo, hi, ids, off, vel, vx, vy, vz, kp)
    coh = cohesion(lo, hi, off, stalled, kp)
    ali = alignment(lo, hi, vel, kp[7])
    if hi > lo:
        dvx, dvy, dvz = alignment(lo, hi, vel, 1.0)
    else:
        dvx, dvy, dvz = vx, vy, vz
    nav = (0.0, 0.0, 0.0)
    tgx, tgy, tgz = 0.0, 0.0, 0.0
    reach = math.inf
    if has_goal:
        tgx, tgy, tgz = gx - px, gy - py, gz - pz
        dist = math.sqrt(tgx * tgx + tgy * tgy + tgz * tgz)
        if dist < 1e-9:
            pull = (0.0, 0.0, 0.0)
        else:
            f = kp[8] * (dist - kp[9]) / dist
            pull = limit3(tgx * f, tgy * f, tgz * f, kp[10])
        damping = kp[11]
        nav = (pull[0] - dvx * damping, pull[1] - dvy * damping, pull[2] - dvz * damping)
        reach = dist
    obst = (0.0, 0.0, 0.0)
    if h_hi > h_lo:
        ax = (nav[0] + coh[0]) + ali[0]
        ay = (nav[1] + coh[1]) + ali[1]
        strength = math.sqrt(ax * ax + ay * ay)
        if not has_goal:
            tgx, tgy = vx, vy
        hn = math.sqrt(tgx * tgx + tgy * tgy)
        has_heading = not hn < 1e-6
        hx, hy = (tgx / hn, tgy / hn) if has_heading else (0.0, 0.0)
        obst = obstacle(
            px, py, pz, vx, vy, vz, has_heading, hx, hy, strength, reach, lo, hi, off, vel,
            has_goal, gx, gy, h_lo, h_hi, hit_index, hit_dist, hit_normal, obs, s_lo, s_hi,
            kept_obstacle, kept_side, chosen, kp,
        )  # fmt: skip
    # v + (forces - v): the current velocity cancels, as in the thesis.
    sx = ((((sep[0] + ali[0]) + coh[0]) + obst[0]) + nav[0]) - vx
    sy = ((((sep[1] + ali[1]) + coh[1]) + obst[1]) + nav[1]) - vy
    sz = ((((sep[2] + ali[2]) + coh[2]) + obst[2]) + nav[2]) - vz
    nvx, nvy, nvz = limit3(vx + sx, vy + sy, vz + sz, kp[20])
    alt_lo, alt_hi = kp[22], kp[23]
    nvx, nvy, nvz = keep_clear(
        nvx, nvy, nvz, lo, hi, off, vel, kp[4], kp[21], kp[24], alt_lo - pz, alt_hi - pz
    )  # fmt: skip
    tx, ty, tz = px + nvx, py + nvy, pz + nvz
    z = alt_lo if alt_lo > tz else tz
    z = alt_hi if alt_hi < z else z
    if z != tz:
        tz = z
        nvz = 0.0
    return (
        tx, ty, tz, nvx, nvy, nvz, sep[0], sep[1], sep[2], ali[0], ali[1], ali[2],
        coh[0], coh[1], coh[2], obst[0], obst[1], obst[2], nav[0], nav[1], nav[2],
    )  # fmt: skip


FAMILY_NAMES = (
    "coincident_direction", "limit3", "separation", "slide_within", "keep_share", "keep_clear",
    "ray_blocked", "group_of", "alignment", "cohesion", "obstacle", "swarm_step",
)  # fmt: skip
"""The functions compiled together (``swarm_step`` and everything it calls)."""


def as_sequences(
    neighbours: Sequence[Any], hits: Sequence[Any]
) -> tuple[list[int], list[float], list[float], list[bool], list[int], list[float], list[float]]:
    """``neighbour_forces.Neighbour`` and ``geometry.SurfaceHit`` lists as the kernel's flat lists:
    (ids, offsets, velocities, stalled, hit indices, distances, normals)."""
    ids = [nb.uav_id for nb in neighbours]
    off = [x for nb in neighbours for x in nb.offset]
    vel = [x for nb in neighbours for x in nb.velocity]
    stalled = [nb.stalled for nb in neighbours]
    return (
        ids, off, vel, stalled,
        [h.index for h in hits], [h.distance for h in hits], [x for h in hits for x in h.normal],
    )  # fmt: skip
