"""The neighbours' terms of Algorithm 1's kernel: the twins of ``neighbour_forces``.

Separation, keep-clear, alignment and cohesion of one UAV over its neighbour rows ``lo <= k
< hi`` (flat sequences, see ``swarmnet.core.flock_kernel``), written for both executions at
once (interpreted, and compiled by numba as part of ``flock_kernel``'s family) under that
module's rules: the same floating-point operations in the same order as
``swarmnet.core.neighbour_forces``.
"""

from __future__ import annotations

import math
from typing import Any

Floats = tuple[float, ...]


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
    """``neighbour_forces.separation_force``."""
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


def slide_within(
    vx: float,
    vy: float,
    vz: float,
    ux: float,
    uy: float,
    uz: float,
    excess: float,
    allowed: float,
    zmin: float,
    zmax: float,
) -> tuple[float, float, float]:
    """One neighbour's slide of ``keep_clear``: ``excess`` of the step's closing along
    ``u`` taken off; if that takes the vertical step out of ``[zmin, zmax]``, the vertical
    step stops at the bound and the horizontal one alone takes off what is left (nothing when
    the neighbour is straight above or below: the factor then holds it). The nearest step
    within both the share and the band: the step never grows."""  # fmt: skip
    nz = vz - excess * uz
    if not (nz > zmax or nz < zmin):
        return (vx - excess * ux, vy - excess * uy, nz)
    nz = zmax if nz > zmax else zmin
    h = ux * ux + uy * uy
    rest = (vx * ux + vy * uy + nz * uz) - allowed
    if h > 1e-12 and rest > 0.0:
        return (vx - rest * ux / h, vy - rest * uy / h, nz)
    return (vx, vy, nz)


def keep_share(gap: float, braking: float, lag: float, nb_along: float) -> float:
    """``neighbour_forces.keep_clear``'s share of one neighbour: the closing (m/loop) a step
    may make on it. Half the ``gap`` left above the clearance. With a finite deceleration
    (``braking`` > 0, ``separation_force``'s factor) also no more than the speed ``c`` the
    vehicle can stop from in that half: ``c * lag`` at its speed for ``lag`` loops, then
    ``c**2 * braking / 2`` braking at twice ``braking_mps2``. A neighbour moving away
    (``nb_along`` > 0, its velocity along the offset) adds what it needs to stop itself."""
    g = 0.0 if gap < 0.0 else gap
    allowed = g / 2.0
    if braking > 0.0:
        away = nb_along if nb_along > 0.0 else 0.0
        room = allowed + away * away * braking / 2.0
        share = (math.sqrt(lag * lag + 2.0 * room * braking) - lag) / braking
        allowed = share if share < allowed else allowed
    return allowed


def keep_clear(
    vx: float,
    vy: float,
    vz: float,
    lo: int,
    hi: int,
    off: Any,
    vel: Any,
    clearance: float,
    braking: float,
    lag: float,
    rise_lo: float,
    rise_hi: float,
) -> tuple[float, float, float]:
    """``neighbour_forces.keep_clear``: the slide in id order within the band, then the one
    factor; ``vel`` the neighbours' velocities."""  # fmt: skip
    if clearance <= 0.0:
        return (vx, vy, vz)
    zmin = 0.0 if rise_lo > 0.0 else rise_lo
    zmax = 0.0 if rise_hi < 0.0 else rise_hi
    vx0, vy0, vz0 = vx, vy, vz
    vz = zmin if zmin > vz else vz
    vz = zmax if zmax < vz else vz
    slid = False
    for k in range(lo, hi):
        ox, oy, oz = off[3 * k], off[3 * k + 1], off[3 * k + 2]
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r < 1e-6:
            continue
        ux, uy, uz = ox / r, oy / r, oz / r
        closing = vx * ux + vy * uy + vz * uz
        nb = vel[3 * k] * ux + vel[3 * k + 1] * uy + vel[3 * k + 2] * uz
        allowed = keep_share(r - clearance, braking, lag, nb)
        if closing > allowed:
            vx, vy, vz = slide_within(
                vx, vy, vz, ux, uy, uz, closing - allowed, allowed, zmin, zmax
            )
            slid = True
    if not slid:
        return (vx0, vy0, vz0)
    factor = 1.0
    for k in range(lo, hi):
        ox, oy, oz = off[3 * k], off[3 * k + 1], off[3 * k + 2]
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r < 1e-6:
            continue
        closing = (vx * ox + vy * oy + vz * oz) / r
        ux, uy, uz = ox / r, oy / r, oz / r
        nb = vel[3 * k] * ux + vel[3 * k + 1] * uy + vel[3 * k + 2] * uz
        allowed = keep_share(r - clearance, braking, lag, nb)
        if closing > allowed + 1e-12:  # neighbour_forces.SLIDE_RESIDUE_M
            ratio = allowed / closing
            if ratio < factor:
                factor = ratio
    if factor == 1.0:
        return (vx, vy, vz)
    return (vx * factor, vy * factor, vz * factor)


def alignment(lo: int, hi: int, vel: Any, gain: float) -> tuple[float, float, float]:
    """``neighbour_forces.alignment_force``: ``gain`` times the neighbours' mean velocity."""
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
    """``neighbour_forces.cohesion_force``: toward the centroid of the neighbours not stalled."""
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
