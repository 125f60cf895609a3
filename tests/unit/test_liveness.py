"""Liveness metrics on hand-made trajectories: arrival times and the longest stall."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.core import liveness as lv

GOAL = (10.0, 0.0, 0.0)
DT = 0.1


def _t(loops: int) -> np.ndarray:
    return np.arange(1, loops + 1) * DT


def _line(xs: list[list[float]]) -> np.ndarray:
    """(T, N, 3) positions on the x axis from rows of x per UAV."""
    a = np.zeros((len(xs), len(xs[0]), 3))
    a[:, :, 0] = xs
    return a


def test_reached_at_is_the_first_time_within_tolerance_and_none_if_never() -> None:
    p = _line([[0.0, 0.0], [9.5, 0.0], [5.0, 0.0], [9.2, 0.0]])
    d = lv.goal_distances(p, GOAL)
    assert lv.reached_at(d, _t(4), tolerance=1.0) == [pytest.approx(0.2), None]


def test_all_reached_at_needs_everyone_there_at_once() -> None:
    # UAV 0 arrives at loop 1 but leaves; UAV 1 arrives at loop 3: never both at once
    # before loop 4.
    p = _line([[0.0, 0.0], [9.5, 0.0], [5.0, 0.0], [5.0, 9.5], [9.5, 9.5]])
    d = lv.goal_distances(p, GOAL)
    assert lv.all_reached_at(d, _t(5), 1.0) == pytest.approx(0.5)
    assert lv.all_reached_at(d[:4], _t(4), 1.0) is None


def test_an_absent_uav_does_not_hold_all_reached_back() -> None:
    p = _line([[0.0, 0.0], [9.5, np.nan]])
    d = lv.goal_distances(p, GOAL)
    assert lv.reached_at(d, _t(2), 1.0) == [pytest.approx(0.2), None]
    assert lv.all_reached_at(d, _t(2), 1.0) == pytest.approx(0.2)


def test_steady_progress_has_no_stall_longer_than_a_metre_takes() -> None:
    # 1 m/s toward the goal: every metre takes 1 s.
    x = np.arange(0.0, 9.0, DT)
    p = _line([[v] for v in x])
    c = lv.centroid_distance(p, GOAL)
    there = lv.all_there(lv.goal_distances(p, GOAL), 1.0)
    assert lv.longest_stall(c, there, _t(len(x))) == pytest.approx(1.0, abs=DT + 1e-9)


def test_a_pause_is_the_longest_stall_and_a_stall_at_the_end_lasts_to_the_end() -> None:
    pause = [[0.0]] * 50 + [[v] for v in np.arange(0.0, 9.0, 0.2)]
    p = _line(pause)
    t = _t(len(pause))
    c = lv.centroid_distance(p, GOAL)
    there = lv.all_there(lv.goal_distances(p, GOAL), 1.0)
    # From the first state: 50 more loops at x = 0, then 5 loops of 0.2 m to make 1 m.
    assert lv.longest_stall(c, there, t) == pytest.approx(5.5)
    stuck = _line([[v] for v in np.arange(0.0, 3.0, 0.2)] + [[3.0]] * 100)
    t = _t(len(stuck))
    c = lv.centroid_distance(stuck, GOAL)
    there = lv.all_there(lv.goal_distances(stuck, GOAL), 1.0)
    assert lv.longest_stall(c, there, t) == pytest.approx(t[-1] - t[11])


def test_oscillating_in_place_is_a_stall_and_being_there_is_not() -> None:
    wobble = [[2.0 + 0.6 * (k % 2)] for k in range(200)]
    p = _line(wobble)
    t = _t(200)
    c = lv.centroid_distance(p, GOAL)
    there = lv.all_there(lv.goal_distances(p, GOAL), 1.0)
    assert lv.longest_stall(c, there, t) == pytest.approx(t[-1] - t[0])
    arrived = _line([[9.5]] * 200)
    c = lv.centroid_distance(arrived, GOAL)
    there = lv.all_there(lv.goal_distances(arrived, GOAL), 1.0)
    assert lv.longest_stall(c, there, t) == 0.0


def _brute_force_stall(dist: list[float], there: list[bool], t: list[float]) -> float:
    """The definition read literally: from every state not there, to progress or the end."""
    best = 0.0
    for a in range(len(t)):
        if there[a]:
            continue
        end = len(t) - 1
        for b in range(a + 1, len(t)):
            if there[b] or dist[b] <= dist[a] - 1.0:
                end = b
                break
        best = max(best, t[end] - t[a])
    return best


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.0, 20.0, allow_nan=False), st.booleans()),
        min_size=1,
        max_size=60,
    )
)
def test_the_tracker_matches_the_definition_read_literally(
    states: list[tuple[float, bool]],
) -> None:
    dist = [d for d, _ in states]
    there = [th and d < 3.0 for d, th in states]
    t = [0.1 * (k + 1) for k in range(len(states))]
    got = lv.longest_stall(np.array(dist), np.array(there), np.array(t))
    assert got == pytest.approx(_brute_force_stall(dist, there, t))


def test_the_live_watch_agrees_with_the_run_metrics() -> None:
    rng = np.random.default_rng(3)
    steps = rng.normal(0.0, 0.1, size=(300, 3, 3))
    steps[:, :, 0] += 0.06  # toward the goal, 10 m away, with noise
    steps[:, :, 1] *= 0.2
    steps[:, :, 2] = 0.0
    steps[100:180] *= -0.2  # a stretch of drifting back
    p = np.cumsum(steps, axis=0)
    t = _t(len(p))
    keys, progress = lv.goal_liveness(p, t, (4, 5, 6), GOAL, 3.0)
    watch = lv.GoalWatch(GOAL, 3.0)
    for k in range(len(p)):
        rows = [tuple(row) for row in p[k].tolist()]
        for uid, row in zip((4, 5, 6), rows, strict=True):
            watch.arrive(uid, float(t[k]), row)  # type: ignore[arg-type]
        watch.swarm(float(t[k]), rows)  # type: ignore[arg-type]
    reached = keys["reached_at_s"]
    assert isinstance(reached, dict)
    assert {str(u): round(v, 6) for u, v in watch.reached_at.items()} == {
        u: v for u, v in reached.items() if v is not None
    }
    assert keys["all_reached_at_s"] == (
        None if watch.all_reached_at is None else round(watch.all_reached_at, 6)
    )
    assert progress["longest_stall_s"] == pytest.approx(watch.stall.longest_s)
    assert len(watch.reached_at) == 3 and watch.all_reached_at is not None
    assert watch.stall.longest_s > 5.0  # the drift back is a stall
