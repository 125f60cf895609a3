"""The reach guard (``swarmnet.core.reach_guard``): no step ends where another UAV may be."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmnet.core.agent import SwarmAgent
from swarmnet.core.params import SwarmParams
from swarmnet.core.reach_guard import GuardParams, ReachGuard
from swarmnet.core.types import Odometry, Vec3

DT = 0.1
PARAMS = GuardParams(speed_mps=2.5, clearance_m=1.0)


def odom(uav: int, stamp: float, position: Vec3, seq: int = 0) -> Odometry:
    return Odometry(uav, seq, stamp, position, (0.0, 0.0, 0.0))


def test_a_step_toward_a_uav_known_only_long_ago_is_held() -> None:
    guard = ReachGuard(0, {0: (0.0, 0.0, 5.0), 1: (3.0, 0.0, 5.0)}, PARAMS)
    toward = (0.2, 0.0, 0.0)
    # At t = 0 the other is where it spawned: 3 m - 0.25 m reach leaves room for the step.
    assert guard.scale((0.0, 0.0, 5.0), toward, 0.0, DT) == 1.0
    # 0.8 s later, nothing heard: it may be 2.25 m closer, inside the 1 m clearance.
    assert guard.scale((0.0, 0.0, 5.0), toward, 0.8, DT) == 0.0
    assert guard.held == 1
    # Heard again, fresh and where it was: the step is clear.
    guard.note(odom(1, 0.8, (3.0, 0.0, 5.0)), 0.8)
    assert guard.scale((0.0, 0.0, 5.0), toward, 0.8, DT) == 1.0


def test_a_shorter_step_is_taken_when_the_full_one_is_not_clear() -> None:
    guard = ReachGuard(0, {0: (0.0, 0.0, 5.0), 1: (1.5, 0.0, 5.0)}, PARAMS)
    # Reach 0.25 m + clearance 1 m = 1.25 m: the full 0.4 m step ends 1.1 m away, half of it
    # 1.3 m away.
    assert guard.scale((0.0, 0.0, 5.0), (0.4, 0.0, 0.0), 0.0, DT) == 0.5


def test_moving_away_from_fresh_data_is_allowed_inside_the_clearance() -> None:
    guard = ReachGuard(0, {0: (0.0, 0.0, 5.0), 1: (1.0, 0.0, 5.0)}, PARAMS)
    away, toward = (-0.2, 0.0, 0.0), (0.2, 0.0, 0.0)
    guard.note(odom(1, 1.0, (1.0, 0.0, 5.0)), 1.0)
    assert guard.scale((0.0, 0.0, 5.0), away, 1.0, DT) == 1.0
    assert guard.scale((0.0, 0.0, 5.0), toward, 1.0, DT) == 0.0
    # The same data 0.5 s old is not fresh: only a hold.
    assert guard.scale((0.0, 0.0, 5.0), away, 1.5, DT) == 0.0


def test_older_and_far_future_stamps_do_not_replace_a_record() -> None:
    guard = ReachGuard(0, {0: (0.0, 0.0, 0.0), 1: (9.0, 0.0, 0.0)}, PARAMS)
    guard.note(odom(1, 2.0, (5.0, 0.0, 0.0)), 2.0)
    guard.note(odom(1, 1.0, (7.0, 0.0, 0.0)), 2.0)  # older
    guard.note(odom(1, 9.0, (50.0, 0.0, 0.0)), 2.0)  # claimed 7 s in the future
    guard.note(odom(7, 2.0, (1.0, 0.0, 0.0)), 2.0)  # not of the swarm
    assert guard.positions[0] == (5.0, 0.0, 0.0) and guard.stamps[0] == 2.0


def test_bad_parameters_name_the_field() -> None:
    with pytest.raises(ValueError, match="clearance_m"):
        GuardParams(speed_mps=1.0, clearance_m=0.0)


def fly(n: int, seconds: float, guarded: bool, rng: np.random.Generator) -> float:
    """``n`` UAVs spawned on a 1.6 m grid all fly at full speed toward one point while the radio
    delivers each position late (0-1.5 s) or not at all (60 %); the closest pair, m."""
    side = math.ceil(math.sqrt(n))
    pos = np.array([[1.6 * (i % side), 1.6 * (i // side), 5.0] for i in range(n)])
    roster = {i: tuple(pos[i]) for i in range(n)}
    guards = [ReachGuard(i, roster, PARAMS) for i in range(n)]  # type: ignore[arg-type]
    v_step = PARAMS.speed_mps / 1.25 * DT  # what Algorithm 1 may fly per loop
    goal = pos.mean(axis=0)
    in_flight: list[tuple[float, int, Odometry]] = []
    closest = math.inf
    for k in range(round(seconds / DT)):
        t = k * DT
        for i in range(n):
            if rng.random() > 0.6:
                in_flight.append((t + rng.uniform(0.0, 1.5), i, odom(i, t, tuple(pos[i]))))
        due = [m for m in in_flight if m[0] <= t]
        in_flight = [m for m in in_flight if m[0] > t]
        for _, receiver, message in due:
            for g in range(n):
                if g != receiver:
                    guards[g].note(message, t)
        new = pos.copy()
        for i in range(n):
            to_goal = goal - pos[i] + rng.uniform(-1.0, 1.0, 3) * np.array([1.0, 1.0, 0.0])
            step = to_goal / max(1e-9, float(np.linalg.norm(to_goal))) * v_step
            share = guards[i].scale(tuple(pos[i]), tuple(step), t, DT) if guarded else 1.0  # type: ignore[arg-type]
            new[i] = pos[i] + share * step
        pos = new
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        d[np.diag_indices(n)] = np.inf
        closest = min(closest, float(d.min()))
    return closest


def test_a_swarm_without_news_gets_slower_not_closer_than_the_clearance() -> None:
    # Unguarded, the same flight collides (the test can fail): everyone converges on the point.
    assert fly(16, 6.0, guarded=False, rng=np.random.default_rng(3)) < 0.3
    for seed in range(3):
        assert fly(16, 6.0, guarded=True, rng=np.random.default_rng(seed)) >= PARAMS.clearance_m


def test_the_agent_holds_a_step_toward_a_uav_it_no_longer_hears() -> None:
    params = SwarmParams()
    agent = SwarmAgent(0, params, None, (10.0, 0.0, 5.0), (2.0, 10.0))
    own = Odometry(0, 0, 0.0, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    free = agent.decide(own, 0.0)
    assert free.target[0] > 0.01  # toward the goal
    agent.guard = ReachGuard(0, {0: (0.0, 0.0, 5.0), 1: (2.5, 0.0, 5.0)}, PARAMS)
    late = Odometry(0, 5, 0.5, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    held = agent.decide(late, 0.5)
    assert held.target == late.position and held.velocity == (0.0, 0.0, 0.0)
    # Its stale odometry (older than the neighbour timeout) is refused by the table, but it
    # tells the guard where the other was: far enough behind to step on.
    agent.hear(odom(1, 0.3, (-6.0, 0.0, 5.0), seq=1), 1.4)
    assert (
        agent.decide(Odometry(0, 14, 1.4, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0)), 1.4).target[0] > 0.01
    )
    assert agent.rejected["stale"] == 1 and not agent.table


def test_a_uav_gone_silent_while_others_are_heard_stands_where_it_was() -> None:
    roster = {0: (0.0, 0.0, 5.0), 1: (2.0, 0.0, 5.0), 2: (-9.0, 0.0, 5.0)}
    guard = ReachGuard(0, roster, PARAMS)
    toward = (0.2, 0.0, 0.0)
    guard.note(odom(1, 1.0, (2.0, 0.0, 5.0)), 1.0)  # UAV 1's last word (then it died)
    guard.note(odom(2, 1.0, (-9.0, 0.0, 5.0)), 1.0)
    # Everyone's news equally late (an overloaded radio path): UAV 1's ball grows, a hold.
    assert guard.scale((0.0, 0.0, 5.0), toward, 2.0, DT) == 0.0
    # UAV 2 heard on, UAV 1 silent for 2 s of the others' news: it stands where it was, and
    # a step that ends 1.8 m from there (more than clearance + one loop of reach) is taken.
    for k in range(11, 33):
        guard.note(odom(2, k * DT, (-9.0, 0.0, 5.0), seq=k), k * DT)
    assert guard.scale((0.0, 0.0, 5.0), toward, 3.2, DT) == 1.0
    assert guard.scale((0.6, 0.0, 5.0), toward, 3.2, DT) < 1.0  # but not into it
