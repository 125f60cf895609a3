"""The forces a UAV's neighbours exert in one step of Algorithm 1, in loop units (m/loop).

Separation (a linear ramp plus a look-ahead safety barrier), alignment, cohesion (leaving out
stalled neighbours), navigation toward the goal, and ``keep_clear``, which shortens a step
that would close on a neighbour past the clearance. ``swarmnet.core.flocking.swarm_step``
adds them up; ``swarmnet.core.obstacle_steering`` has the obstacles' term.

Everything here is a pure function of its arguments: no I/O, no clocks, no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from swarmnet.core.neighbour_kernel import coincident_direction, keep_share, slide_within
from swarmnet.core.params import CohesionParams, NavigationParams, SeparationParams
from swarmnet.core.types import ZERO3, Vec3, limit, scale, sub


@dataclass(frozen=True, slots=True)
class Neighbour:
    """A localized neighbour: position relative to me, velocity in m/loop."""

    uav_id: int
    offset: Vec3
    """Neighbour's position minus mine (both from odometry), m."""
    velocity: Vec3
    stalled: bool = False
    """Behind me and without progress toward the goal for ``cohesion.patience_s``: cohesion
    stops waiting for it (separation still keeps clear of it)."""


def separation_force(
    neighbours: Sequence[Neighbour],
    params: SeparationParams,
    velocity: Vec3 = ZERO3,
    braking: float = 0.0,
) -> Vec3:
    """Sum over neighbours closer than ``d`` of a push away from each (linear ramp + safety).

    The safety term looks ahead: it acts on the distance left after braking, ``r -
    braking * closing**2`` (``closing`` the speed at which the pair approaches, m/loop;
    ``braking`` = 1 / (2 * deceleration) in loop units), so a UAV that cannot stop at once
    (a real multirotor) reacts in time. The ramp, which sets the lattice, sees ``r`` itself.
    """
    d, s = params.distance_m, params.safety_distance_m
    fx = fy = fz = 0.0
    vx, vy, vz = velocity
    for nb in neighbours:
        ox, oy, oz = nb.offset
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r >= d:
            continue
        if r < 1e-6:
            # Coincident estimates: push along a fixed, id-dependent direction so two UAVs
            # that see each other at the same point move apart instead of staying put.
            ux, uy = coincident_direction(nb.uav_id)
            uz = 0.0
            r = 0.0
        else:
            ux, uy, uz = -ox / r, -oy / r, -oz / r
        magnitude = params.gain * (d - r) / d
        # Closing speed: the neighbour's velocity relative to mine along u (it -> me).
        closing = (
            (nb.velocity[0] - vx) * ux + (nb.velocity[1] - vy) * uy + (nb.velocity[2] - vz) * uz
        )
        left = r - braking * closing * closing if closing > 0 else r
        if left < s:
            magnitude += params.safety_gain * (s - max(left, 0.0)) / s
        fx += magnitude * ux
        fy += magnitude * uy
        fz += magnitude * uz
    return (fx, fy, fz)


SLIDE_RESIDUE_M = 1e-12
"""Closing left by the slide's rounding that the factor ignores: inside the clearance a share
is 0, and a residue of 1e-17 m there would scale the whole step to 0."""


def _uav_id(nb: Neighbour) -> int:
    return nb.uav_id


def keep_clear(
    velocity: Vec3,
    neighbours: Sequence[Neighbour],
    clearance: float,
    rise: tuple[float, float] = (-math.inf, math.inf),
    braking: float = 0.0,
    lag: float = 0.0,
) -> Vec3:
    """``velocity`` changed so the step closes on no neighbour by more than ``(r - clearance)
    / 2`` (``r`` the neighbour's distance, the closing the step's component toward it);
    unchanged when no neighbour binds, or ``clearance`` is 0.

    Each UAV takes half of the gap left above ``clearance``, so a pair that both obey it
    stays at least ``clearance`` apart, whatever the forces (up to localization error). With
    ``braking`` > 0 (a vehicle that cannot stop at once, ``separation_force``'s factor) the
    share is also no more than the speed it can stop from in that half after ``lag`` loops
    (``neighbour_kernel.keep_share``): the ideal tracker's share carried multirotors through
    each other in planar crowds.

    Two passes. First the step slides: neighbour by neighbour in id order, the part of it
    that closes on that neighbour past what it allows is taken off, so a UAV held by one
    neighbour still moves across it (a crowd pressed toward a goal flows instead of
    standing). A later neighbour's share can put back some closing on an earlier one, so
    then, as a guarantee, the whole step is scaled by the one factor that satisfies every
    neighbour. Moving away from a neighbour, or past it, is never limited by that neighbour.

    ``rise`` is the vertical step the altitude band leaves (``alt_min - z``, ``alt_max - z``):
    the saturation after this takes off whatever goes past it, so the closings are those of
    the step within it (and of no step at all, which the band always allows here), and a
    slide that would go past it slides along the band instead. Without that a UAV at the
    ceiling kept clear of a neighbour below by stepping up, the ceiling took the climb away,
    and the pair closed (1000 UAVs in 3D: 0.64 m apart, a collision).
    """
    if clearance <= 0.0:
        return velocity
    zmin = 0.0 if rise[0] > 0.0 else rise[0]
    zmax = 0.0 if rise[1] < 0.0 else rise[1]
    vx, vy, vz = velocity
    vz = zmin if zmin > vz else vz
    vz = zmax if zmax < vz else vz
    slid = False
    # The slide depends on its order: id order, however the caller listed them (the kernel
    # and the batched rows take them so), so a step does not depend on a list's order.
    # Each neighbour's (offset, distance, share), kept for the factor's pass.
    held: list[tuple[float, float, float, float, float]] = []
    for nb in sorted(neighbours, key=_uav_id):
        ox, oy, oz = nb.offset
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r < 1e-6:
            continue  # no direction to close along: separation's fixed push sorts it out
        ux, uy, uz = ox / r, oy / r, oz / r
        closing = vx * ux + vy * uy + vz * uz
        nvx, nvy, nvz = nb.velocity
        allowed = keep_share(r - clearance, braking, lag, nvx * ux + nvy * uy + nvz * uz)
        held.append((ox, oy, oz, r, allowed))
        if closing > allowed:
            vx, vy, vz = slide_within(
                vx, vy, vz, ux, uy, uz, closing - allowed, allowed, zmin, zmax
            )
            slid = True
    if not slid:
        return velocity  # no neighbour's share exceeded: nothing for the factor to hold
    factor = 1.0
    for ox, oy, oz, r, allowed in held:
        closing = (vx * ox + vy * oy + vz * oz) / r
        if closing > allowed + SLIDE_RESIDUE_M:
            factor = min(factor, allowed / closing)
    if factor == 1.0:
        return (vx, vy, vz)
    return (vx * factor, vy * factor, vz * factor)


def cohesion_force(neighbours: Sequence[Neighbour], params: CohesionParams) -> Vec3:
    """``gain`` times the vector to the centroid of the neighbours not ``stalled``, capped at
    ``max_m`` (zero without such neighbours)."""
    n = 0
    cx = cy = cz = 0.0
    for nb in neighbours:
        if nb.stalled:
            continue
        n += 1
        cx += nb.offset[0]
        cy += nb.offset[1]
        cz += nb.offset[2]
    if n == 0:
        return ZERO3
    k = params.gain / n
    return limit((k * cx, k * cy, k * cz), params.max_m)


def alignment_force(neighbours: Sequence[Neighbour], gain: float) -> Vec3:
    """``gain`` times the neighbours' mean velocity (zero without neighbours)."""
    if not neighbours:
        return ZERO3
    k = gain / len(neighbours)
    # Summed one by one from 0.0 in id order (not ``sum()``, which Python 3.12 compensates):
    # the batched step adds slot by slot in the same order.
    sx = sy = sz = 0.0
    for nb in neighbours:
        sx += nb.velocity[0]
        sy += nb.velocity[1]
        sz += nb.velocity[2]
    return (k * sx, k * sy, k * sz)


def navigation_force(
    position: Vec3, velocity: Vec3, goal: Vec3 | None, params: NavigationParams
) -> Vec3:
    """Capped pull toward the goal, minus damping of ``velocity`` (zero without a goal).

    ``velocity`` is what the damping acts on: the neighbours' mean velocity (what alignment
    carries forward), or the UAV's own when it has none. Damping the neighbours' mean keeps
    the swarm's common velocity contracting even when that mean is a loop or more old (radio
    delay): own velocity against delayed alignment makes a two-loop oscillation grow (the
    roots of z^2 + c z - a have product -a, so with a >= 1 one lies outside the unit circle).

    The pull is ``gain * (dist - standoff)`` along the goal direction: inside the standoff
    it pushes out, so the goal is a point to gather around rather than to occupy. A plain
    linear pull also admits "one UAV parked on the goal, the rest ringed round it" as a
    stable end state; the standoff removes it and leaves the ring of Fig. 36/37.
    """
    if goal is None:
        return ZERO3
    to_goal = sub(goal, position)
    dist = math.sqrt(to_goal[0] * to_goal[0] + to_goal[1] * to_goal[1] + to_goal[2] * to_goal[2])
    if dist < 1e-9:
        pull = ZERO3
    else:
        pull = limit(scale(to_goal, params.gain * (dist - params.standoff_m) / dist), params.max_m)
    return sub(pull, scale(velocity, params.damping))
