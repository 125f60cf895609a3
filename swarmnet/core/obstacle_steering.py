"""Obstacle avoidance in one step of Algorithm 1: repulsion and the steer-around term.

``obstacle_force`` pushes a UAV away from every obstacle within range and, when an obstacle
blocks the way ahead, steers it along the surface round a side it keeps until the obstacle no
longer blocks; which side depends on the obstacle's size against the group's (``Group``,
``group_of``): a wall is passed together, a tree splits the swarm. Loop units (m/loop).

Everything here is a pure function of its arguments: no I/O, no clocks, no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from swarmnet.core.geometry import (
    ObstacleField,
    SurfaceHit,
    horizontal_half_width,
    obstacle_centre,
    ray_blocked,
)
from swarmnet.core.neighbour_forces import Neighbour, alignment_force
from swarmnet.core.params import ObstacleParams
from swarmnet.core.types import ZERO3, Vec3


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
