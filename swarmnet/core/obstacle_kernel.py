"""The obstacles' term of Algorithm 1's kernel: the twins of ``obstacle_steering``.

Repulsion and the steer-around term of one UAV over its hits ``h_lo <= m < h_hi``, with its
group (``group_of``) and the way ahead (``ray_blocked``), on the flat obstacle table ``obs``
(``OBSTACLE_WIDTH`` floats an obstacle), written for both executions at once under
``swarmnet.core.flock_kernel``'s rules: the same floating-point operations in the same order
as ``swarmnet.core.obstacle_steering`` and ``geometry.ray_blocked``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmnet.core.neighbour_kernel import Floats, alignment

if TYPE_CHECKING:
    from swarmnet.core.obstacle_arrays import ObstacleArrays

OBSTACLE_WIDTH = 10
"""Floats per obstacle in ``obs``: cylinder (1.0 or 0.0), centre x, y, radius, half size x,
y, z low, z high, size x, y."""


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


def obstacle_table(arrays: ObstacleArrays) -> np.ndarray:
    """The obstacles as the kernel's flat table ``obs`` (``OBSTACLE_WIDTH`` floats each): the
    very numbers ``geometry`` takes from the obstacles (``half`` is ``size / 2``)."""
    table = np.zeros((arrays.size, OBSTACLE_WIDTH))
    table[:, 0] = arrays.cylinder
    table[:, 1:3] = arrays.centre
    table[:, 3] = arrays.radius
    table[:, 4:6] = arrays.half[:, :2]
    table[:, 6] = arrays.z_lo
    table[:, 7] = arrays.z_hi
    table[:, 8:10] = arrays.box_size[:, :2]
    return table.reshape(-1)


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
    """``obstacle_steering.group_of``: (centroid x, y, radius, velocity x, y, heading x, y,
    size)."""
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


def obstacle(
    px: float, py: float, pz: float, vx: float, vy: float, vz: float, has_heading: bool,
    hx: float, hy: float, strength: float, reach: float, lo: int, hi: int, off: Any, vel: Any,
    has_goal: bool, gx: float, gy: float, h_lo: int, h_hi: int, hit_index: Any, hit_dist: Any,
    hit_normal: Any, obs: Any, s_lo: int, s_hi: int, kept_obstacle: Any, kept_side: Any,
    chosen: Any, kp: Floats,
) -> tuple[float, float, float]:  # fmt: skip
    """``obstacle_steering.obstacle_force``; the sides chosen go into ``chosen``. ``hx, hy`` the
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
        # The tangent along the surface (obstacle_steering._tangent): a vertical normal counts as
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
