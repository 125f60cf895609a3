"""Unit tests of the flocking forces and one Algorithm-1 step."""

from __future__ import annotations

import math

import pytest

from swarmnet.core.flocking import swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import (
    Neighbour,
    alignment_force,
    cohesion_force,
    navigation_force,
    separation_force,
)
from swarmnet.core.params import (
    CohesionParams,
    NavigationParams,
    SeparationParams,
    SwarmParams,
)
from swarmnet.core.types import Box, Cylinder, norm

SEP = SeparationParams()


def nb(i: int, offset: tuple[float, float, float], v: tuple[float, float, float] = (0, 0, 0)):
    return Neighbour(i, offset, v)


def test_separation_acts_only_within_d_and_pushes_away() -> None:
    assert separation_force([nb(1, (4.01, 0, 0))], SEP) == (0.0, 0.0, 0.0)
    f = separation_force([nb(1, (2.0, 0, 0))], SEP)
    assert f[0] < 0 and f[1] == f[2] == 0.0
    assert f[0] == pytest.approx(-SEP.gain * (SEP.distance_m - 2.0) / SEP.distance_m)


def test_separation_is_summed_not_averaged() -> None:
    one = separation_force([nb(1, (2.0, 0, 0))], SEP)
    two = separation_force([nb(1, (2.0, 0, 0)), nb(2, (2.0, 0, 0))], SEP)
    assert two[0] == pytest.approx(2 * one[0])


def test_safety_term_only_below_safety_distance() -> None:
    just_outside = separation_force([nb(1, (SEP.safety_distance_m + 0.01, 0, 0))], SEP)
    ramp_only = SEP.gain * (SEP.distance_m - SEP.safety_distance_m - 0.01) / SEP.distance_m
    assert -just_outside[0] == pytest.approx(ramp_only)
    inside = separation_force([nb(1, (0.5, 0, 0))], SEP)
    assert -inside[0] > SEP.gain  # the steep term dominates at close range


def test_coincident_neighbours_are_pushed_apart() -> None:
    f = separation_force([nb(3, (0.0, 0.0, 0.0))], SEP)
    assert norm(f) > 0


def test_cohesion_points_at_centroid() -> None:
    f = cohesion_force([nb(1, (2, 0, 0)), nb(2, (0, 4, 0))], CohesionParams(gain=0.5, max_m=5.0))
    assert f == pytest.approx((0.5, 1.0, 0.0))
    assert cohesion_force([], CohesionParams()) == (0.0, 0.0, 0.0)


def test_alignment_is_gain_times_mean_velocity() -> None:
    f = alignment_force([nb(1, (1, 0, 0), (0.2, 0, 0)), nb(2, (0, 1, 0), (0, 0.4, 0))], 1.5)
    assert f == pytest.approx((0.15, 0.3, 0.0))


def test_navigation_pulls_to_goal_capped_and_reverses_inside_standoff() -> None:
    p = NavigationParams()
    far = navigation_force((0, 0, 0), (0, 0, 0), (100, 0, 0), p)
    assert far == pytest.approx((p.max_m, 0, 0))
    inside = navigation_force((0.5, 0, 0), (0, 0, 0), (0, 0, 0), p)
    assert inside[0] > 0, "inside the standoff the goal pushes out"
    damped = navigation_force((0, 0, 0), (0.1, 0, 0), (100, 0, 0), p)
    assert damped[0] == pytest.approx(p.max_m - p.damping * 0.1)
    assert navigation_force((0, 0, 0), (1, 0, 0), None, p) == (0.0, 0.0, 0.0)


def test_step_cancels_own_velocity_limits_speed_and_saturates_altitude() -> None:
    params = SwarmParams()
    # Alone, no goal: the new velocity is the sum of the forces = 0, whatever v was.
    alone = swarm_step((0, 0, 5), (0.3, 0, 0), [], None, None, (5.0, 5.0), params)
    assert alone.velocity == (0.0, 0.0, 0.0)
    # A neighbour very close below: the push is limited to the loop distance...
    below = [nb(1, (0, 0, -0.2))]
    pushed = swarm_step((0, 0, 5), (0, 0, 0), below, None, None, (2, 10), params)
    assert norm(pushed.velocity) == pytest.approx(params.loop_distance_m)
    assert pushed.target[2] == pytest.approx(5 + params.loop_distance_m)
    # ... the target's altitude is saturated at the upper limit, and no vertical velocity
    # goes on to the tracker then.
    held = swarm_step((0, 0, 5), (0, 0, 0), below, None, None, (2, 5.1), params)
    assert held.target[2] == 5.1
    assert held.velocity[2] == 0.0


def test_obstacle_repels_along_outward_normal() -> None:
    field = ObstacleField((Cylinder(2.0, 0.0, 0.5),))
    r = swarm_step((0, 0, 5), (0, 0, 0), [], field, None, (5, 5), SwarmParams())
    assert r.forces.obstacle[0] < 0 and abs(r.forces.obstacle[1]) < 1e-9


def test_blocked_uav_steers_round_a_tree_on_its_own_side() -> None:
    field = ObstacleField((Cylinder(6.0, 0.0, 1.0),))
    goal = (30.0, 0.0, 5.0)
    left = swarm_step((0, 0.4, 5), (0.1, 0, 0), [], field, goal, (5, 5), SwarmParams())
    right = swarm_step((0, -0.4, 5), (0.1, 0, 0), [], field, goal, (5, 5), SwarmParams())
    assert left.forces.obstacle[1] > 0 and right.forces.obstacle[1] < 0
    assert left.sides == {0: 1} and right.sides == {0: -1}


def test_a_group_dead_centre_on_a_wall_agrees_on_one_side() -> None:
    field = ObstacleField((Box((6.0, 0.0, 5.0), (1.0, 20.0, 10.0)),))
    goal = (30.0, 0.0, 5.0)
    # Three UAVs almost symmetric about the wall's centre line: all take the same side.
    members = [(0.0, 0.3, 5.0), (0.0, -0.35, 5.0), (0.5, 0.0, 5.0)]
    sides = set()
    for i, p in enumerate(members):
        others = [
            nb(j, tuple(q[k] - p[k] for k in range(3))) for j, q in enumerate(members) if j != i
        ]
        sides.add(swarm_step(p, (0.1, 0, 0), others, field, goal, (5, 5), SwarmParams()).sides[0])
    assert len(sides) == 1


def test_a_wall_is_passed_on_the_groups_side_and_the_choice_is_kept() -> None:
    field = ObstacleField((Box((6.0, 0.0, 5.0), (1.0, 20.0, 10.0)),))
    goal = (30.0, 0.0, 5.0)
    # This UAV is left of the wall's centre line but its group is mostly to the right.
    group = [nb(1, (0, -3.0, 0)), nb(2, (0, -4.0, 0))]
    r = swarm_step((0, 0.5, 5), (0.1, 0, 0), group, field, goal, (5, 5), SwarmParams())
    assert r.sides == {0: -1} and r.forces.obstacle[1] < 0
    # Remembered: the next step keeps the side even if the group now looks left.
    group_left = [nb(1, (0, 3.0, 0)), nb(2, (0, 4.0, 0))]
    r2 = swarm_step(
        (0, 0.5, 5), (0.1, 0, 0), group_left, field, goal, (5, 5), SwarmParams(), r.sides
    )
    assert r2.sides == {0: -1}


def test_no_steer_when_the_way_is_clear() -> None:
    field = ObstacleField((Cylinder(6.0, 5.0, 1.0),))
    r = swarm_step((0, 0, 5), (0.1, 0, 0), [], field, (30, 0, 5), (5, 5), SwarmParams())
    assert r.sides == {} and r.forces.obstacle == (0.0, 0.0, 0.0)


def test_loop_units_match_loop_rate() -> None:
    p = SwarmParams(loop_rate_hz=20.0, loop_distance_m=0.1)
    assert p.loop_period_s == pytest.approx(0.05)
    assert math.isclose(p.loop_distance_m * p.loop_rate_hz, 2.0)  # the speed cap, m/s


@pytest.mark.parametrize("x", [8.15, 8.45, 8.75])
def test_a_uav_pressed_against_a_tree_abeam_is_steered_forward(x: float) -> None:
    """Issue 12: inside the clearance, abeam of the tree and just past it, the way is on.

    The tree is on the UAV's left, its neighbours ahead and to the left pull it into the
    tree; passing on the right (side -1) must lead forward, not back to the front side.
    """
    field = ObstacleField((Cylinder(8.45, -3.80, 0.57),))
    ahead = [nb(1, (10.0, 2.3, 0.0)), nb(2, (12.0, 1.8, 0.0))]
    r = swarm_step(
        (x, -5.45, 5.0), (0.0, 0.0, 0.0), ahead, field, (80.0, 0.0, 5.0), (5, 5),
        SwarmParams(), {0: -1},
    )  # fmt: skip
    assert r.sides == {0: -1}
    assert r.velocity[0] > 0.1, f"steered back at x = {x}: {r.forces.obstacle}"


def test_cohesion_leaves_out_stalled_neighbours_and_is_capped() -> None:
    params = CohesionParams(gain=0.5, max_m=0.4)
    waiting = [nb(1, (0.4, 0, 0)), Neighbour(2, (-30.0, 0, 0), (0, 0, 0), stalled=True)]
    assert cohesion_force(waiting, params) == pytest.approx((0.2, 0.0, 0.0))
    assert cohesion_force(waiting[1:], params) == (0.0, 0.0, 0.0)
    far = cohesion_force([nb(1, (30.0, 40.0, 0))], params)
    assert norm(far) == pytest.approx(0.4) and far[0] / far[1] == pytest.approx(0.75)
