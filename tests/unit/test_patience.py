"""The agent's patience with stragglers: who counts for cohesion (issue 12)."""

from __future__ import annotations

import pytest

from swarmnet.core.agent import SwarmAgent
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Odometry, Vec3

GOAL = (100.0, 0.0, 5.0)
PATIENCE = SwarmParams().cohesion.patience_s


def _fly(
    agent: SwarmAgent, others: dict[int, Vec3], start: float, until: float, me: Vec3
) -> dict[int, bool]:
    """Hear ``others`` (fixed positions) each loop from ``start`` to ``until``; the stalled
    flags at the end."""
    flags: dict[int, bool] = {}
    k = round(start * 10)
    while (t := k * 0.1) <= until + 1e-9:
        for uid, p in others.items():
            agent.hear(Odometry(uid, k, t, p, (0.0, 0.0, 0.0)), t)
        own = Odometry(0, k, t, me, (0.0, 0.0, 0.0))
        flags = {nb.uav_id: nb.stalled for nb in agent.neighbours(own, t)}
        k += 1
    return flags


def _agent() -> SwarmAgent:
    return SwarmAgent(0, SwarmParams(), None, GOAL, (5.0, 5.0))


def test_a_straggler_behind_is_waited_for_patience_s_then_not() -> None:
    agent = _agent()
    behind = {1: (20.0, 0.0, 5.0), 2: (48.0, 2.0, 5.0)}  # 30 m and 2 m farther than me
    assert _fly(agent, behind, 0.0, PATIENCE - 0.5, (50.0, 0.0, 5.0)) == {1: False, 2: False}
    assert _fly(agent, behind, PATIENCE, PATIENCE + 0.5, (50.0, 0.0, 5.0)) == {1: True, 2: False}


def test_progress_renews_patience_but_oscillating_in_place_does_not() -> None:
    agent = _agent()
    me = (50.0, 0.0, 5.0)
    t = PATIENCE + 1.0
    _fly(agent, {1: (20.0, 0.0, 5.0)}, 0.0, t, me)
    # Forth and back by 0.8 m is no progress; 1 m closer than its best is.
    assert _fly(agent, {1: (20.8, 0.0, 5.0)}, t + 0.1, t + 1.0, me) == {1: True}
    assert _fly(agent, {1: (20.0, 0.0, 5.0)}, t + 1.1, t + 2.0, me) == {1: True}
    assert _fly(agent, {1: (21.1, 0.0, 5.0)}, t + 2.1, t + 3.0, me) == {1: False}


def test_a_straggler_that_drops_out_of_range_and_back_is_not_new() -> None:
    agent = _agent()
    me = (50.0, 0.0, 5.0)
    _fly(agent, {1: (20.0, 0.0, 5.0)}, 0.0, PATIENCE + 1.0, me)
    agent.prune(1000.0)  # lost: no odometry for far longer than the timeout
    assert agent.table == {}
    agent.hear(Odometry(1, 10_000, 1000.0, (20.0, 0.0, 5.0), (0.0, 0.0, 0.0)), 1000.0)
    own = Odometry(0, 10_000, 1000.0, me, (0.0, 0.0, 0.0))
    flags = {nb.uav_id: nb.stalled for nb in agent.neighbours(own, 1000.0)}
    assert flags == {1: True}


def test_without_a_goal_or_a_time_nobody_is_stalled() -> None:
    agent = SwarmAgent(0, SwarmParams(), None, None, (5.0, 5.0))
    assert _fly(agent, {1: (20.0, 0.0, 5.0)}, 0.0, PATIENCE + 1.0, (50.0, 0.0, 5.0)) == {1: False}
    own = Odometry(0, 0, 0.0, (50.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    assert [nb.stalled for nb in _agent().neighbours(own)] == []


@pytest.mark.parametrize("field", ["patience_s", "progress_m"])
def test_patience_parameters_are_validated(field: str) -> None:
    from swarmnet.core.params import CohesionParams

    with pytest.raises(ValueError, match=field):
        CohesionParams(**{field: 0.0})  # type: ignore[arg-type]
