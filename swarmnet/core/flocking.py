"""One step of Algorithm 1 for one UAV: the flocking forces added up, in loop units (m/loop).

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

The neighbours' forces are ``swarmnet.core.neighbour_forces``, the obstacles' term
``swarmnet.core.obstacle_steering``; this module adds them up.

Everything here is a pure function of its arguments: no I/O, no clocks, no randomness.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import (
    Neighbour,
    alignment_force,
    cohesion_force,
    keep_clear,
    navigation_force,
    separation_force,
)
from swarmnet.core.obstacle_steering import group_of, obstacle_force
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import ZERO3, Vec3, add, limit, sub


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
    lag = params.response_loops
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
    lo, hi = altitude_limits
    rise = (lo - position[2], hi - position[2])  # the vertical step the band leaves
    new_velocity = keep_clear(
        new_velocity, neighbours, params.separation.clearance_m, rise, braking, lag
    )
    target = add(position, new_velocity)
    z = min(max(target[2], lo), hi)
    if z != target[2]:
        # Saturated: no vertical velocity goes on to the tracker's feed-forward. Otherwise a
        # planar multirotor's small vertical tracking errors, fed back through alignment
        # (gain > 1), grow into a climb-and-sink oscillation against the clamp.
        target = (target[0], target[1], z)
        new_velocity = (new_velocity[0], new_velocity[1], 0.0)
    forces = Forces(separation, alignment, cohesion, obstacle, navigation)
    return StepResult(target, new_velocity, forces, chosen)
