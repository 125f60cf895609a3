"""MPC tracker: limits honoured by the reference, status checks, fallback, braking, presets."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import SolverOutage

from swarmnet.core.mpc import PRESETS, AxisLimits, MpcParams, MpcTracker
from swarmnet.core.types import Vec3

DT = 0.005
STEPS_PER_SOLVE = 20  # 10 Hz solves on a 200 Hz grid, as the flight stack runs it
START: Vec3 = (0.0, 0.0, 5.0)


def tracker(
    preset: str = "medium", params: MpcParams | None = None, outage: SolverOutage | None = None
) -> MpcTracker:
    horizontal, vertical = PRESETS[preset]
    if outage is None:
        return MpcTracker(params or MpcParams(), horizontal, vertical, START)
    return MpcTracker(params or MpcParams(), horizontal, vertical, START, planner=outage.planner)


def run(t: MpcTracker, seconds: float) -> dict[str, float]:
    """Solve at 10 Hz and propagate at 200 Hz; returns the peaks of the reference."""
    peaks = {"v_h": 0.0, "a_h": 0.0, "v_z": 0.0, "a_z": 0.0, "j": 0.0}
    for k in range(round(seconds / DT)):
        if k % STEPS_PER_SOLVE == 0:
            t.solve()
        _, v, a, j = t.reference
        peaks["v_h"] = max(peaks["v_h"], math.hypot(v[0], v[1]))
        peaks["a_h"] = max(peaks["a_h"], math.hypot(a[0], a[1]))
        peaks["v_z"] = max(peaks["v_z"], abs(v[2]))
        peaks["a_z"] = max(peaks["a_z"], abs(a[2]))
        peaks["j"] = max(peaks["j"], *(abs(c) for c in j))
        t.propagate(DT)
    return peaks


def test_presets_are_the_mrs_values() -> None:
    assert PRESETS["slow"][0] == AxisLimits(1.0, 1.0, 20.0)
    assert PRESETS["medium"][0] == AxisLimits(4.0, 2.0, 40.0)
    assert PRESETS["fast"][0] == AxisLimits(8.0, 4.0, 60.0)
    for horizontal, vertical in PRESETS.values():
        assert vertical.v_max <= horizontal.v_max


@pytest.mark.parametrize("preset", ["slow", "medium", "fast"])
@pytest.mark.parametrize("goal", [(10.0, 0.0, 5.0), (7.0, -7.0, 5.0), (3.0, 4.0, 12.0)])
def test_reference_reaches_goal_within_limits(preset: str, goal: Vec3) -> None:
    t = tracker(preset)
    t.set_goal(goal)
    peaks = run(t, 20.0)
    horizontal, vertical = PRESETS[preset]
    # The horizontal *norm* is limited (the boxes are shared along the direction of travel).
    assert peaks["v_h"] <= horizontal.v_max * 1.01
    assert peaks["a_h"] <= horizontal.a_max * 1.01
    assert peaks["v_z"] <= vertical.v_max + 1e-9
    assert peaks["a_z"] <= vertical.a_max + 1e-9
    assert peaks["j"] <= horizontal.j_max + 1e-9
    assert t.failures == 0
    p, v, _, _ = t.reference
    assert math.dist(p, goal) < 0.02
    assert math.hypot(*v) < 0.01


def test_step_overshoot_is_small() -> None:
    t = tracker()
    t.set_goal((10.0, 0.0, 5.0))
    farthest = 0.0
    for _ in range(150):
        t.solve()
        for _ in range(STEPS_PER_SOLVE):
            t.propagate(DT)
        farthest = max(farthest, t.reference[0][0])
    assert farthest - 10.0 < 0.1


def test_injected_failures_follow_the_shifted_plan() -> None:
    outage = SolverOutage()
    healthy, failing = tracker(), tracker(outage=outage)
    for t in (healthy, failing):
        t.set_goal((10.0, 0.0, 5.0))
        run(t, 1.0)
    outage.fail(5)
    plan_end = [list(p) for p in failing._plans]
    for k in range(5 * STEPS_PER_SOLVE):
        if k % STEPS_PER_SOLVE == 0:
            assert not failing.solve()
        failing.propagate(DT)
    assert failing.failures == 5
    assert failing._plans == plan_end  # the old plan was kept, not replaced
    p, v, a, _ = failing.reference
    assert all(math.isfinite(c) for c in (*p, *v, *a))
    # Integrating the kept plan is what the healthy tracker planned half a second earlier,
    # so the two stay close; and re-planning afterwards works again.
    run(healthy, 0.5)
    assert math.dist(p, healthy.reference[0]) < 0.05
    assert failing.solve()


def test_exhausted_plan_brakes_to_a_stop() -> None:
    outage = SolverOutage()
    t = tracker(outage=outage)
    t.set_goal((30.0, 0.0, 5.0))
    run(t, 3.0)  # cruising at v_max
    outage.fail(10_000)
    run(t, 15.0)  # the 8 s plan runs out, then the braking law takes over
    p, v, a, _ = t.reference
    assert all(math.isfinite(c) for c in (*p, *v, *a))
    assert math.hypot(*v) < 0.05
    assert t.failures > 100


def test_real_solver_failure_is_detected_and_never_raises() -> None:
    # One ADMM iteration cannot converge: OSQP reports max-iter, the tracker must notice.
    t = tracker(params=MpcParams(max_iter=1, exact_when_free=False))
    t.set_goal((5.0, 0.0, 5.0))
    run(t, 2.0)
    assert t.failures == t.solves == 20
    assert not t.last_ok
    p, v, _, _ = t.reference
    assert p == pytest.approx(START)  # the (zero) fallback plan holds the start
    assert math.hypot(*v) == 0.0


def test_chasing_a_goal_just_ahead_is_smooth() -> None:
    # The swarm loop's use: every 0.1 s a new goal ~0.3 m ahead of the current reference.
    t = tracker()
    accelerations = []
    for k in range(100):
        p = t.reference[0]
        heading = 0.02 * k
        t.set_goal((p[0] + 0.3 * math.cos(heading), p[1] + 0.3 * math.sin(heading), 5.0))
        t.solve()
        for _ in range(STEPS_PER_SOLVE):
            t.propagate(DT)
        accelerations.append(math.hypot(*t.reference[2][:2]))
    assert t.failures == 0
    speed = math.hypot(*t.reference[1][:2])
    assert 0.1 < speed < 1.0
    # Smooth: after the start-up no big swings of the acceleration from loop to loop.
    swings = [abs(b - a) for a, b in zip(accelerations[20:], accelerations[21:], strict=False)]
    assert max(swings) < 0.05


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("horizon_steps", 1, "horizon_steps: must be >= 2, got 1"),
        ("step_s", 0.0, "step_s: must be > 0, got 0.0"),
        ("weight_velocity", -1.0, "weight_velocity: must be >= 0, got -1.0"),
    ],
)
def test_params_validate(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        MpcParams(**{field: value})  # type: ignore[arg-type]


def test_axis_limits_validate() -> None:
    with pytest.raises(ValueError, match="j_max: must be > 0, got -3"):
        AxisLimits(1.0, 1.0, -3.0)


def test_feedforward_reference_moves_within_limits_and_is_held_after_the_timeout() -> None:
    t = tracker()
    t.set_goal(START, velocity=(3.0, 0.0, 0.0))
    peaks = run(t, 0.5)
    assert t.setpoint == pytest.approx((1.5, 0.0, 5.0))  # goal + velocity * 0.5 s
    horizontal, _ = PRESETS["medium"]
    assert peaks["v_h"] <= horizontal.v_max * 1.01
    assert peaks["j"] <= horizontal.j_max + 1e-9
    run(t, 20.0)  # no new command: after the timeout the point reached is held
    held = (3.0 * MpcParams().feedforward_timeout_s, 0.0, 5.0)
    assert t.setpoint == pytest.approx(held)
    p, v, _, _ = t.reference
    assert math.dist(p, held) < 0.02
    assert math.hypot(*v) < 0.01
    assert t.failures == 0


def test_feedforward_tracks_a_moving_reference_exactly_in_steady_state() -> None:
    t = tracker()
    for k in range(100):  # refreshed at 10 Hz: the moving point x = 2 m/s * time
        t.set_goal((0.2 * k, 0.0, 5.0), velocity=(2.0, 0.0, 0.0))
        run(t, 0.1)
    p, v, a, _ = t.reference
    assert p[0] == pytest.approx(20.0, abs=0.01)
    assert v[0] == pytest.approx(2.0, abs=0.01)
    assert abs(a[0]) < 0.01
    assert p[1:] == (0.0, 5.0)  # the axes without feed-forward stayed put (skipped)


def test_feedforward_velocity_is_clipped_to_the_preset() -> None:
    t = tracker()
    t.set_goal(START, velocity=(6.0, 8.0, -5.0))
    assert t.goal_velocity == pytest.approx((2.4, 3.2, -2.0))  # |v_h| = 4, |v_z| = 2
    t.set_goal(START)
    assert t.goal_velocity is None
    assert t.setpoint == START


def test_feedforward_solver_failure_keeps_the_plan() -> None:
    outage = SolverOutage()
    t = tracker(outage=outage)
    t.set_goal(START, velocity=(2.0, 1.0, 0.0))
    run(t, 2.0)
    outage.fail(3)
    run(t, 0.3)
    assert t.failures == 3
    assert t.solve()
    p, v, a, _ = t.reference
    assert all(math.isfinite(c) for c in (*p, *v, *a))


def test_a_plan_inside_the_box_is_the_exact_optimum_and_osqp_is_asked_otherwise() -> None:
    from swarmnet.core.mpc import AxisPlanner

    lim = PRESETS["medium"][0]
    params = MpcParams()
    exact = AxisPlanner(params, lim)
    admm = AxisPlanner(replace(params, exact_when_free=False, eps=1e-9, max_iter=100_000), lim)
    n = params.horizon_steps
    box = np.concatenate([np.full(n, lim.v_max), np.full(n, lim.a_max)])
    # A goal 0.3 m ahead: no limit binds, both land on the same optimum.
    near = exact.solve((0.0, 0.5, 0.0), 0.3, box)
    assert exact.last_status == "exact" and near is not None
    assert near == pytest.approx(admm.solve((0.0, 0.5, 0.0), 0.3, box), abs=1e-4)
    # 30 m away from rest: the unconstrained plan would exceed v_max, so OSQP plans.
    far = exact.solve((0.0, 0.0, 0.0), 30.0, box)
    assert exact.last_status != "exact" and far is not None
    assert max(abs(j) for j in far) <= lim.j_max * (1 + 1e-3)
