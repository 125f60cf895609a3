"""The flocking forces and one step of Algorithm 1, for one UAV, in loop units (m/loop).

The thesis's loop (seed, Algorithm 1)::

    steering     = separation + alignment + cohesion + obstacle + navigation - v
    v_new        = limit(v + steering, loop_distance)
    v_new        = keep_clear(v_new)   # ours: no neighbour closed on past the clearance
    p_new        = p + v_new
    p_new.z      = clamp(p_new.z, alt_min, alt_max)     # saturation (see below)
    fly_to(p_new)

The pseudocode writes ``altitude = limit - altitude``; its text says the altitude is
*saturated* between the limits, which is what we implement. Because ``v + steering`` cancels
``v``, the new velocity is the sum of the forces, and velocity persists only through alignment.

Everything here is a pure function of its arguments: no I/O, no clocks, no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from swarmnet.core.flock_kernel import coincident_direction
from swarmnet.core.geometry import (
    ObstacleField,
    SurfaceHit,
    horizontal_half_width,
    obstacle_centre,
    ray_blocked,
)
from swarmnet.core.params import (
    CohesionParams,
    NavigationParams,
    ObstacleParams,
    SeparationParams,
    SwarmParams,
)
from swarmnet.core.types import ZERO3, Vec3, add, limit, scale, sub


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


@dataclass(frozen=True, slots=True)
class Forces:
    """The five flocking forces of one step, m/loop (kept for recording and tests)."""

    separation: Vec3
    alignment: Vec3
    cohesion: Vec3
    obstacle: Vec3
    navigation: Vec3


@dataclass(frozen=True, slots=True)
class StepResult:
    """What one Algorithm-1 step decides: the target for ``fly_to`` and how it got there."""

    target: Vec3
    velocity: Vec3
    """The limited new velocity, m/loop (no z when the altitude was saturated)."""
    forces: Forces
    sides: dict[int, int]
    """Steer-around side per blocking obstacle, to pass to the next step."""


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


def keep_clear(velocity: Vec3, neighbours: Sequence[Neighbour], clearance: float) -> Vec3:
    """``velocity`` shortened so the step closes on no neighbour by more than ``(r -
    clearance) / 2`` (``r`` the neighbour's distance, the closing the step's component
    toward it); unchanged when no neighbour binds, or ``clearance`` is 0.

    Each UAV takes half of the gap left above ``clearance``, so a pair that both obey it
    stays at least ``clearance`` apart, whatever the forces (up to localization error). The
    whole step is scaled, not turned, so one factor satisfies every neighbour at once;
    moving away from a neighbour, or past it, is never limited by that neighbour.
    """
    if clearance <= 0.0:
        return velocity
    vx, vy, vz = velocity
    factor = 1.0
    for nb in neighbours:
        ox, oy, oz = nb.offset
        r = math.sqrt(ox * ox + oy * oy + oz * oz)
        if r < 1e-6:
            continue  # no direction to close along: separation's fixed push sorts it out
        closing = (vx * ox + vy * oy + vz * oz) / r
        allowed = max(r - clearance, 0.0) / 2.0
        if closing > allowed:
            factor = min(factor, allowed / closing)
    if factor == 1.0:
        return velocity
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


def _horizontal_unit(v: Vec3) -> Vec3 | None:
    # sqrt(x*x + y*y), not math.hypot: numpy has no hypot rounded as Python's.
    n = math.sqrt(v[0] * v[0] + v[1] * v[1])
    if n < 1e-6:
        return None
    return (v[0] / n, v[1] / n, 0.0)


def obstacle_force(
    position: Vec3,
    heading: Vec3 | None,
    strength: float,
    reach: float,
    group: Group,
    hits: Sequence[SurfaceHit],
    field: ObstacleField,
    params: ObstacleParams,
    sides: Mapping[int, int],
    velocity: Vec3 = ZERO3,
    braking: float = 0.0,
) -> tuple[Vec3, dict[int, int]]:
    """Repulsion from each obstacle within range, plus a steer-around term when blocked.

    ``heading`` is where the UAV means to go (toward the goal, else along its velocity), or
    None; ``strength`` the size of the attraction (navigation + cohesion + alignment) that
    the steer-around redirects along the surface; ``reach`` how far ahead the way matters
    (the goal's distance, else unbounded).
    ``group`` describes the UAV and its neighbours. Which way round an obstacle: an obstacle
    wider than the group (a wall) is passed the way the neighbours already move sideways, or
    if they do not yet, on the side the group's centroid is on, so the group goes round
    together; a narrower one (a tree) on the UAV's own nearer side, so the swarm splits and
    re-forms behind it. That is
    the thesis's observation (Fig. 40-43) that disintegration depends on the obstacle's size
    relative to the swarm. ``sides`` holds the side (+1 left / -1 right of the attraction)
    chosen earlier for each still-blocking obstacle: once chosen, a side is kept until the
    obstacle no longer blocks, so a UAV dead behind a tree does not dither between sides.
    As for separation, the safety barrier acts on the distance left after braking from the
    UAV's ``velocity`` toward the surface. Returns the force and the updated side choices.
    """
    fx = fy = fz = 0.0
    r, s = params.range_m, params.safety_distance_m
    h = _horizontal_unit(heading) if heading is not None else None
    chosen: dict[int, int] = {}
    for hit in hits:
        nx, ny, nz = hit.normal
        if hit.distance < r:
            ramp = min((r - hit.distance) / r, 1.5)
            push = params.gain * ramp * ramp
            approach = -(velocity[0] * nx + velocity[1] * ny + velocity[2] * nz)
            left = hit.distance - braking * approach * approach if approach > 0 else hit.distance
            if left < s:
                push += params.safety_gain * (s - max(left, 0.0)) / s
            fx += push * nx
            fy += push * ny
            fz += push * nz
        if h is None or params.tangential_gain == 0.0:
            continue
        obstacle = field.obstacles[hit.index]
        # Blocked when the way ahead (up to the look-ahead, or the goal if nearer) meets
        # the obstacle grown by the safety distance.
        if not ray_blocked(position, h, min(params.lookahead_m, reach), obstacle, s):
            continue
        centre = obstacle_centre(obstacle, position[2])
        across = (-h[1], h[0], 0.0)
        side = sides.get(hit.index)
        if side is None:
            g = _horizontal_unit(group.heading) or h
            group_across = (-g[1], g[0], 0.0)
            if group.size > 1 and horizontal_half_width(obstacle, group_across) > group.radius:
                drift = group.velocity[0] * group_across[0] + group.velocity[1] * group_across[1]
                if abs(drift) > params.follow_speed_m:
                    side = 1 if drift > 0 else -1
                else:
                    side = _group_side(group.centroid, centre, group_across, params.tie_band_m)
            else:
                side = _choose_side(position, centre, across)
        chosen[hit.index] = side
        tangent = _tangent(hit, across, side)
        look = params.lookahead_m
        k = params.tangential_gain * strength * min(max((look - hit.distance) / look, 0.0), 1.0)
        fx += k * tangent[0]
        fy += k * tangent[1]
    return (fx, fy, fz), chosen


def _choose_side(position: Vec3, centre: Vec3, across: Vec3) -> int:
    """A UAV's own nearer side round a narrow obstacle: +1 left of the centre line, else -1."""
    offset = (position[0] - centre[0]) * across[0] + (position[1] - centre[1]) * across[1]
    return 1 if offset >= 0 else -1


def _group_side(centroid: Vec3, centre: Vec3, across: Vec3, tie_band: float) -> int:
    """The side a group takes round a wide obstacle: the one its centroid is on.

    Every member sees nearly the same centroid, so they agree, except when it lies almost on
    the centre line, where odometry noise would split them; within ``tie_band`` of the line
    all take the same fixed side (+1) instead.
    """
    offset = (centroid[0] - centre[0]) * across[0] + (centroid[1] - centre[1]) * across[1]
    return -1 if offset < -tie_band else 1


def _tangent(hit: SurfaceHit, across: Vec3, side: int) -> Vec3:
    """Horizontal unit vector along the obstacle's surface, circling it on ``side``.

    Passing on the left (+1) is circling the obstacle clockwise seen from above, on the right
    (-1) anticlockwise: the surface normal turned by -90 or +90 degrees. That tangent leads
    forward all the way round the near half of the obstacle, abeam included. Choosing it
    instead by its sign along ``across`` (the sideways direction of the heading) is the same
    in front of the obstacle but ill-defined abeam, where the tangent is perpendicular to
    ``across``, and backward beyond it: a UAV held inside the clearance there (cohesion
    pressing it against a tree) was sent back and forth past the abeam point at the full
    loop distance, every loop, for minutes (issue 12).
    """
    # A vertical normal (above or below a box) has no horizontal direction: treat it as
    # head-on, the normal against the heading.
    n = _horizontal_unit(hit.normal) or (-across[1], across[0], 0.0)
    if side > 0:
        return (n[1], -n[0], 0.0)
    return (-n[1], n[0], 0.0)


@dataclass(frozen=True, slots=True)
class Group:
    """What a UAV knows of its group (itself and its neighbours), for obstacle decisions."""

    centroid: Vec3
    radius: float
    """Largest horizontal distance of a member from the centroid, m."""
    velocity: Vec3
    """Neighbours' mean velocity, m/loop (zero without neighbours)."""
    heading: Vec3
    """Where the group means to go: centroid to goal, else its mean velocity."""
    size: int
    """Members, the UAV included."""


def group_of(position: Vec3, neighbours: Sequence[Neighbour], goal: Vec3 | None) -> Group:
    """Centroid, horizontal radius and mean neighbour velocity of the UAV's group."""
    n = len(neighbours) + 1
    sx = sy = 0.0
    for nb in neighbours:
        sx += nb.offset[0]
        sy += nb.offset[1]
    cx = position[0] + sx / n
    cy = position[1] + sy / n
    dx, dy = position[0] - cx, position[1] - cy
    radius = math.sqrt(dx * dx + dy * dy)
    for nb in neighbours:
        dx, dy = position[0] + nb.offset[0] - cx, position[1] + nb.offset[1] - cy
        radius = max(radius, math.sqrt(dx * dx + dy * dy))
    velocity = alignment_force(neighbours, 1.0)
    heading = (goal[0] - cx, goal[1] - cy, 0.0) if goal is not None else velocity
    return Group((cx, cy, position[2]), radius, velocity, heading, n)


def swarm_step(
    position: Vec3,
    velocity: Vec3,
    neighbours: Sequence[Neighbour],
    field: ObstacleField | None,
    goal: Vec3 | None,
    altitude_limits: tuple[float, float],
    params: SwarmParams,
    sides: Mapping[int, int] | None = None,
) -> StepResult:
    """One iteration of Algorithm 1 for one UAV.

    ``position`` and ``velocity`` (m/loop) come from the UAV's own odometry; ``neighbours``
    from the odometry others broadcast. ``neighbours`` should be in a fixed order (by id) so
    float sums, and hence trajectories, are reproducible.
    """
    # Braking distance per (m/loop)^2 of closing speed: v^2 / (2 a), in loop units.
    braking = params.loop_rate_hz**2 / (2.0 * params.braking_mps2)  # 0 when inf
    separation = separation_force(neighbours, params.separation, velocity, braking)
    cohesion = cohesion_force(neighbours, params.cohesion)
    alignment = alignment_force(neighbours, params.alignment.gain)
    damped = alignment_force(neighbours, 1.0) if neighbours else velocity
    navigation = navigation_force(position, damped, goal, params.navigation)
    obstacle = ZERO3
    chosen: dict[int, int] = {}
    if field is not None and len(field):
        hits = field.within(position, max(params.obstacle.range_m, params.obstacle.lookahead_m))
        if hits:
            attraction = add(add(navigation, cohesion), alignment)
            heading = sub(goal, position) if goal is not None else velocity
            strength = math.sqrt(attraction[0] * attraction[0] + attraction[1] * attraction[1])
            group = group_of(position, neighbours, goal)
            reach = math.inf
            if goal is not None:
                gx, gy, gz = goal[0] - position[0], goal[1] - position[1], goal[2] - position[2]
                reach = math.sqrt(gx * gx + gy * gy + gz * gz)
            obstacle, chosen = obstacle_force(
                position,
                heading,
                strength,
                reach,
                group,
                hits,
                field,
                params.obstacle,
                sides or {},
                velocity,
                braking,
            )
    # v + (forces - v): the current velocity cancels, as in the thesis.
    steering = sub(
        add(add(add(add(separation, alignment), cohesion), obstacle), navigation), velocity
    )
    new_velocity = limit(add(velocity, steering), params.loop_distance_m)
    # The forces' step, shortened so it closes on no neighbour past the clearance: in a
    # planar crowd a tree's barrier (4x as steep as a neighbour's) pushed a UAV onto its
    # neighbour, and made it swing at the loop distance (docs/design.md, issue 12).
    new_velocity = keep_clear(new_velocity, neighbours, params.separation.clearance_m)
    target = add(position, new_velocity)
    lo, hi = altitude_limits
    z = min(max(target[2], lo), hi)
    if z != target[2]:
        # Saturated: no vertical velocity goes on to the tracker's feed-forward. Otherwise a
        # planar multirotor's small vertical tracking errors, fed back through alignment
        # (gain > 1), grow into a climb-and-sink oscillation against the clamp.
        target = (target[0], target[1], z)
        new_velocity = (new_velocity[0], new_velocity[1], 0.0)
    forces = Forces(separation, alignment, cohesion, obstacle, navigation)
    return StepResult(target, new_velocity, forces, chosen)
