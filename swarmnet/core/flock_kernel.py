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
  ``OBSTACLE_WIDTH * j`` (:func:`obstacle_row`);
* the sides kept from its previous step are rows ``s_lo <= q < s_hi`` of ``kept_obstacle``
  and ``kept_side``; the side chosen for hit m is written into ``chosen[m]`` (0: none);
* ``kp``: the constants of :func:`constants`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from swarmnet.core.params import SwarmParams

Floats = tuple[float, ...]

OBSTACLE_WIDTH = 10
"""Floats per obstacle in ``obs``: cylinder (1.0 or 0.0), centre x, y, radius, half size x,
y, z low, z high, size x, y."""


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
        params.loop_distance_m, braking, lo, hi,
    )  # fmt: skip
    # All floats (a parameter written as an integer is the same number; one type to compile).
    return tuple(float(v) for v in values)


def obstacle_row(
    cylinder: bool, centre: tuple[float, float], radius: float, size: tuple[float, float, float],
    z_lo: float, z_hi: float,
) -> Floats:  # fmt: skip
    """Obstacle's ``OBSTACLE_WIDTH`` floats (a box's ``radius`` unused, a cylinder's
    ``size`` unused): the half sizes are ``size / 2``, as ``geometry`` computes them."""
    return (
        1.0 if cylinder else 0.0, centre[0], centre[1], radius, size[0] / 2, size[1] / 2,
        z_lo, z_hi, size[0], size[1],
    )  # fmt: skip


def coincident_direction(uav_id: int) -> tuple[float, float]:
    """The horizontal unit push away from a neighbour seen at my own position, by its id.

    One function of the id for every execution (the scalar, batched and compiled steps)."""
    angle = 2.0 * math.pi * ((uav_id * 0.618033988749895) % 1.0)
    return (-math.cos(angle), -math.sin(angle))


def limit3(x: float, y: float, z: float, max_norm: float) -> tuple[float, float, float]:
    """``types.limit``: scaled down to ``max_norm`` if longer; unchanged otherwise."""
    n = math.sqrt(x * x + y * y + z * z)
    if n <= max_norm or n == 0.0:
        return (x, y, z)
    k = max_norm / n
    return (x * k, y * k, z * k)


def separation(
    lo: int, hi: int, ids: Any, off: Any, vel: Any, vx: float, vy: float, vz: float, kp: Floats
) -> tuple[float, float, float]:
    """``flocking.separation_force``."""
    d, s, gain, safety_gain, braking = kp[0], kp[1], kp[2], kp[3], kp[21]
    fx = 0.0
    fy = 0.0
    fz = 0.0
    for k in range(lo, hi):
        ox, oy, oz = off[3 * k], off[3 * k + 1], off[3 * k + 2]
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r >= d:
            continue
        if r < 1e-6:
            ux, uy = coincident_direction(ids[k])
            uz = 0.0
            r = 0.0
        else:
            ux, uy, uz = -ox / r, -oy / r, -oz / r
        magnitude = gain * (d - r) / d
        closing = (vel[3 * k] - vx) * ux + (vel[3 * k + 1] - vy) * uy + (vel[3 * k + 2] - vz) * uz
        left = r - braking * closing * closing if closing > 0 else r
        if left < s:
            magnitude += safety_gain * (s - (0.0 if left < 0.0 else left)) / s
        fx += magnitude * ux
        fy += magnitude * uy
        fz += magnitude * uz
    return (fx, fy, fz)


def keep_clear(
    vx: float, vy: float, vz: float, lo: int, hi: int, off: Any, clearance: float
) -> tuple[float, float, float]:
    """``flocking.keep_clear``."""
    if clearance <= 0.0:
        return (vx, vy, vz)
    factor = 1.0
    for k in range(lo, hi):
        ox, oy, oz = off[3 * k], off[3 * k + 1], off[3 * k + 2]
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r < 1e-6:
            continue
        closing = (vx * ox + vy * oy + vz * oz) / r
        gap = r - clearance
        allowed = (0.0 if gap < 0.0 else gap) / 2.0
        if closing > allowed:
            ratio = allowed / closing
            if ratio < factor:
                factor = ratio
    if factor == 1.0:
        return (vx, vy, vz)
    return (vx * factor, vy * factor, vz * factor)


def ray_blocked(
    px: float, py: float, pz: float, hx: float, hy: float, length: float, obs: Any, j: int,
    clearance: float,
) -> bool:  # fmt: skip
    """``geometry.ray_blocked`` of obstacle ``j`` of ``obs``."""
    b = OBSTACLE_WIDTH * j
    if not (obs[b + 6] - clearance <= pz and pz <= obs[b + 7] + clearance):
        return False
    cx, cy = obs[b + 1], obs[b + 2]
    if obs[b] != 0.0:
        rx, ry = cx - px, cy - py
        radius = obs[b + 3] + clearance
        along = rx * hx + ry * hy
        lateral_sq = (rx * rx + ry * ry) - along * along
        if lateral_sq > radius * radius:
            return False
        half_chord = math.sqrt(radius * radius - lateral_sq)
        return along + half_chord > 0.0 and along - half_chord < length
    t_enter = 0.0
    t_exit = length
    for axis in range(2):
        o = px if axis == 0 else py
        d = hx if axis == 0 else hy
        c = cx if axis == 0 else cy
        half = obs[b + 4 + axis] + clearance
        if abs(d) < 1e-12:
            if abs(o - c) > half:
                return False
            continue
        t1, t2 = (c - half - o) / d, (c + half - o) / d
        if t1 > t2:
            t1, t2 = t2, t1
        if t1 > t_enter:
            t_enter = t1
        if t2 < t_exit:
            t_exit = t2
        if t_enter > t_exit:
            return False
    return True


def group_of(
    px: float, py: float, lo: int, hi: int, off: Any, vel: Any, has_goal: bool, gx: float,
    gy: float,
) -> tuple[float, float, float, float, float, float, float, float]:  # fmt: skip
    """``flocking.group_of``: (centroid x, y, radius, velocity x, y, heading x, y, size)."""
    n = hi - lo + 1
    sx = 0.0
    sy = 0.0
    for k in range(lo, hi):
        sx += off[3 * k]
        sy += off[3 * k + 1]
    cx = px + sx / n
    cy = py + sy / n
    dx, dy = px - cx, py - cy
    radius = math.sqrt(dx * dx + dy * dy)
    for k in range(lo, hi):
        dx, dy = px + off[3 * k] - cx, py + off[3 * k + 1] - cy
        r = math.sqrt(dx * dx + dy * dy)
        if r > radius:
            radius = r
    mvx, mvy, _mvz = alignment(lo, hi, vel, 1.0)
    if has_goal:
        hx, hy = gx - cx, gy - cy
    else:
        hx, hy = mvx, mvy
    return (cx, cy, radius, mvx, mvy, hx, hy, float(n))


def alignment(lo: int, hi: int, vel: Any, gain: float) -> tuple[float, float, float]:
    """``flocking.alignment_force``: ``gain`` times the neighbours' mean velocity."""
    if hi <= lo:
        return (0.0, 0.0, 0.0)
    k = gain / (hi - lo)
    sx = 0.0
    sy = 0.0
    sz = 0.0
    for q in range(lo, hi):
        sx += vel[3 * q]
        sy += vel[3 * q + 1]
        sz += vel[3 * q + 2]
    return (k * sx, k * sy, k * sz)


def cohesion(lo: int, hi: int, off: Any, stalled: Any, kp: Floats) -> tuple[float, float, float]:
    """``flocking.cohesion_force``: toward the centroid of the neighbours not stalled."""
    n = 0
    cx = 0.0
    cy = 0.0
    cz = 0.0
    for k in range(lo, hi):
        if stalled[k]:
            continue
        n += 1
        cx += off[3 * k]
        cy += off[3 * k + 1]
        cz += off[3 * k + 2]
    if n == 0:
        return (0.0, 0.0, 0.0)
    g = kp[5] / n
    return limit3(g * cx, g * cy, g * cz, kp[6])


def obstacle(
    px: float, py: float, pz: float, vx: float, vy: float, vz: float, has_heading: bool,
    hx: float, hy: float, strength: float, reach: float, lo: int, hi: int, off: Any, vel: Any,
    has_goal: bool, gx: float, gy: float, h_lo: int, h_hi: int, hit_index: Any, hit_dist: Any,
    hit_normal: Any, obs: Any, s_lo: int, s_hi: int, kept_obstacle: Any, kept_side: Any,
    chosen: Any, kp: Floats,
) -> tuple[float, float, float]:  # fmt: skip
    """``flocking.obstacle_force``; the sides chosen go into ``chosen``. ``hx, hy`` the
    heading's horizontal unit (when ``has_heading``)."""
    r, s, gain, safety_gain, tangential = kp[12], kp[13], kp[14], kp[15], kp[16]
    look, follow, tie_band, braking = kp[17], kp[18], kp[19], kp[21]
    length = reach if reach < look else look
    fx = 0.0
    fy = 0.0
    fz = 0.0
    have_group = False
    group = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for m in range(h_lo, h_hi):
        chosen[m] = 0
        d = hit_dist[m]
        nx, ny, nz = hit_normal[3 * m], hit_normal[3 * m + 1], hit_normal[3 * m + 2]
        if d < r:
            ramp = (r - d) / r
            if ramp > 1.5:
                ramp = 1.5
            push = gain * ramp * ramp
            approach = -(vx * nx + vy * ny + vz * nz)
            left = d - braking * approach * approach if approach > 0 else d
            if left < s:
                push += safety_gain * (s - (0.0 if left < 0.0 else left)) / s
            fx += push * nx
            fy += push * ny
            fz += push * nz
        if not has_heading or tangential == 0.0:
            continue
        j = hit_index[m]
        if not ray_blocked(px, py, pz, hx, hy, length, obs, j, s):
            continue
        b = OBSTACLE_WIDTH * j
        ccx, ccy = obs[b + 1], obs[b + 2]
        ax, ay = -hy, hx  # across the heading
        side = 0
        for q in range(s_lo, s_hi):
            if kept_obstacle[q] == j:
                side = kept_side[q]
                break
        if side == 0:
            if not have_group:
                group = group_of(px, py, lo, hi, off, vel, has_goal, gx, gy)
                have_group = True
            g_cx, g_cy, g_radius, g_vx, g_vy, g_hx, g_hy, g_size = group
            gn = math.sqrt(g_hx * g_hx + g_hy * g_hy)
            if gn < 1e-6:
                ux, uy = hx, hy
            else:
                ux, uy = g_hx / gn, g_hy / gn
            gax, gay = -uy, ux  # the group's sideways direction
            if obs[b] != 0.0:
                half = obs[b + 3]
            else:
                half = abs(gax) * obs[b + 8] / 2 + abs(gay) * obs[b + 9] / 2
            if g_size > 1.0 and half > g_radius:
                drift = g_vx * gax + g_vy * gay
                if abs(drift) > follow:
                    side = 1 if drift > 0 else -1
                else:
                    offset = (g_cx - ccx) * gax + (g_cy - ccy) * gay
                    side = -1 if offset < -tie_band else 1
            else:
                offset = (px - ccx) * ax + (py - ccy) * ay
                side = 1 if offset >= 0 else -1
        chosen[m] = side
        # The tangent along the surface (flocking._tangent): a vertical normal counts as
        # head-on, the normal against the heading.
        nn = math.sqrt(nx * nx + ny * ny)
        if nn < 1e-6:
            ux, uy = -ay, ax
        else:
            ux, uy = nx / nn, ny / nn
        if side > 0:
            tx, ty = uy, -ux
        else:
            tx, ty = -uy, ux
        clip = (look - d) / look
        clip = 0.0 if clip < 0.0 else clip
        clip = 1.0 if clip > 1.0 else clip
        k = tangential * strength * clip
        fx += k * tx
        fy += k * ty
    return (fx, fy, fz)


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
    nvx, nvy, nvz = keep_clear(nvx, nvy, nvz, lo, hi, off, kp[4])
    tx, ty, tz = px + nvx, py + nvy, pz + nvz
    alt_lo, alt_hi = kp[22], kp[23]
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
    "coincident_direction", "limit3", "separation", "keep_clear", "ray_blocked", "group_of",
    "alignment", "cohesion", "obstacle", "swarm_step",
)  # fmt: skip
"""The functions compiled together (``swarm_step`` and everything it calls)."""


def as_sequences(
    neighbours: Sequence[Any], hits: Sequence[Any]
) -> tuple[list[int], list[float], list[float], list[bool], list[int], list[float], list[float]]:
    """``flocking.Neighbour`` and ``geometry.SurfaceHit`` lists as the kernel's flat lists:
    (ids, offsets, velocities, stalled, hit indices, distances, normals)."""
    ids = [nb.uav_id for nb in neighbours]
    off = [x for nb in neighbours for x in nb.offset]
    vel = [x for nb in neighbours for x in nb.velocity]
    stalled = [nb.stalled for nb in neighbours]
    return (
        ids, off, vel, stalled,
        [h.index for h in hits], [h.distance for h in hits], [x for h in hits for x in h.normal],
    )  # fmt: skip
