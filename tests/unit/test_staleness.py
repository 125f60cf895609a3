"""The overload rule (``swarmnet.core.staleness``): nothing on time, wider and slower when late."""

from __future__ import annotations

import math

from swarmnet.core.agent import SwarmAgent
from swarmnet.core.params import SwarmParams
from swarmnet.core.staleness import MIN_SPEED_SCALE, adapt, margin_m, speed_scale
from swarmnet.core.types import Odometry

P = SwarmParams()
DT = P.loop_period_s


def test_on_time_data_leaves_the_parameters_as_they_are() -> None:
    assert adapt(P, []) is P
    # Up to one loop of lateness (and of own lag) is normal and counts nothing.
    assert adapt(P, [((1.0, 0.0, 0.0), DT), ((0.5, 0.0, 0.0), 0.0)], lag_s=DT) is P


def test_a_late_near_neighbour_widens_the_separation_and_slows_down() -> None:
    late = DT + 0.3
    out = adapt(P, [((2.0, 0.0, 0.0), late)])
    m = margin_m(0.3, P)
    assert math.isclose(m, 2 * P.loop_distance_m * P.loop_rate_hz * 0.3)
    assert math.isclose(out.separation.distance_m, P.separation.distance_m + m)
    assert math.isclose(out.separation.safety_distance_m, P.separation.safety_distance_m + m)
    assert math.isclose(out.loop_distance_m, P.loop_distance_m * speed_scale(0.3))
    assert out.loop_distance_m < P.loop_distance_m
    # The rest of Algorithm 1 is untouched.
    assert out.cohesion == P.cohesion and out.navigation == P.navigation


def test_a_late_neighbour_far_away_changes_nothing() -> None:
    far = P.separation.distance_m + margin_m(0.3, P) + 1.0
    assert adapt(P, [((far, 0.0, 0.0), DT + 0.3)]) is P


def test_own_lag_slows_down_without_widening() -> None:
    out = adapt(P, [], lag_s=DT + 1.0)
    assert out.separation == P.separation
    assert math.isclose(out.loop_distance_m, P.loop_distance_m * speed_scale(1.0))


def test_the_margin_and_the_slow_down_are_bounded() -> None:
    assert margin_m(1e6, P) == P.separation.distance_m
    assert speed_scale(1e6) == MIN_SPEED_SCALE
    assert speed_scale(0.0) == 1.0


def _odom(uav_id: int, t: float, x: float) -> Odometry:
    return Odometry(uav_id, round(t / DT), t, (x, 0.0, 10.0), (0.0, 0.0, 0.0))


def test_the_agent_keeps_lateness_per_entry_and_slows_its_step() -> None:
    def agent() -> SwarmAgent:
        return SwarmAgent(1, P, None, (100.0, 0.0, 10.0), (0.0, 100.0))

    own = _odom(1, 1.0, 0.0)
    on_time, late = agent(), agent()
    on_time.hear(_odom(2, 1.0, 3.0), 1.0, late_s=0.02)
    late.hear(_odom(2, 1.0, 3.0), 1.0, late_s=0.6)
    assert on_time.late == {} and late.late == {2: 0.6}
    fast, slow = on_time.decide(own, 1.0), late.decide(own, 1.0)
    assert math.hypot(*slow.velocity) < math.hypot(*fast.velocity)
    # Pushed away harder: the separation acts on a wider distance.
    assert slow.forces.separation[0] < fast.forces.separation[0]
    # A newer entry on time clears it; a pruned neighbour takes its lateness along.
    late.hear(_odom(2, 1.1, 3.0), 1.1, late_s=0.0)
    assert late.late == {}
    late.hear(_odom(2, 1.2, 3.0), 1.2, late_s=0.6)
    late.prune(1.2 + P.neighbour_timeout_s + 0.1)
    assert late.late == {} and late.table == {}


def test_the_agent_slows_on_its_own_lag() -> None:
    a = SwarmAgent(1, P, None, (100.0, 0.0, 10.0), (0.0, 100.0))
    own = _odom(1, 1.0, 0.0)
    # A neighbour on time, beyond the separation distance, flying at full speed: alignment
    # carries this UAV at the loop distance.
    a.hear(Odometry(2, 10, 1.0, (10.0, 0.0, 10.0), (2.0, 0.0, 0.0)), 1.0)
    normal = a.decide(own, 1.0)
    a.lag_s = DT + 1.0
    lagging = a.decide(own, 1.0)
    assert math.hypot(*lagging.velocity) < math.hypot(*normal.velocity)
