"""MultirotorVehicle, the whole stack: hover, wind, steps, fallback, determinism, swarm use."""

from __future__ import annotations

import math

import pytest
from conftest import SolverOutage

from swarmnet.core.dynamics import WindParams
from swarmnet.core.flight import FlightParams, MultirotorVehicle
from swarmnet.core.mpc import PRESETS
from swarmnet.core.types import Vec3, norm, sub

HOVER: Vec3 = (0.0, 0.0, 5.0)


def hover_error(params: FlightParams, seconds: float, seed: int = 1) -> float:
    uav = MultirotorVehicle(params, HOVER, seed)
    worst = 0.0
    for _ in range(round(seconds / 0.1)):
        uav.advance(0.1)
        worst = max(worst, math.dist(uav.position, HOVER))
    return worst


def test_hover_60s_without_wind() -> None:
    assert hover_error(FlightParams(), 60.0) < 0.05


@pytest.mark.parametrize("seed", [1, 2])
def test_hover_60s_in_steady_wind_with_gusts(seed: int) -> None:
    wind = WindParams(steady=(3.0, 0.0, 0.0), gust_std=1.0, gust_time_constant=2.0)
    error = hover_error(FlightParams(wind=wind), 60.0, seed)
    assert error < 0.5
    assert error > 0.001  # the wind did act


@pytest.mark.parametrize("preset", ["slow", "medium", "fast"])
@pytest.mark.parametrize("step", [(10.0, 0.0, 0.0), (-6.0, 8.0, 0.0), (0.0, 0.0, 10.0)])
def test_step_of_10m(preset: str, step: Vec3) -> None:
    uav = MultirotorVehicle(FlightParams(preset=preset), HOVER, 3)
    goal = (HOVER[0] + step[0], HOVER[1] + step[1], HOVER[2] + step[2])
    direction = tuple(c / norm(step) for c in step)
    horizontal, vertical = PRESETS[preset]
    limits = vertical if step[2] else horizontal
    uav.fly_to(goal)
    peak_speed = peak_acc = overshoot = 0.0
    last_outside = 0.0
    for _ in range(round(25.0 / uav.dt)):
        uav.advance(uav.dt)
        peak_speed = max(peak_speed, norm(uav.velocity))
        peak_acc = max(peak_acc, norm(uav.acceleration))
        along = sum(d * c for d, c in zip(direction, sub(uav.position, HOVER), strict=True))
        overshoot = max(overshoot, along - norm(step))
        if math.dist(uav.position, goal) > 0.1:
            last_outside = uav.time
    assert last_outside < 20.0  # settled inside 0.1 m and stayed there
    assert math.dist(uav.position, goal) < 0.02
    assert peak_speed <= 1.05 * limits.v_max
    assert peak_acc <= 1.10 * limits.a_max
    assert overshoot < 0.3
    assert peak_speed > 0.5 * min(limits.v_max, 4.0)  # it did not crawl


def test_injected_solver_failure_uses_fallback_and_flight_continues() -> None:
    outage = SolverOutage()
    uav = MultirotorVehicle(FlightParams(), HOVER, 1, planner=outage.planner)
    uav.fly_to((10.0, 0.0, 5.0))
    uav.advance(1.0)
    outage.fail(10)  # one second of failed solves mid-manoeuvre
    uav.advance(1.0)
    assert uav.mpc.failures == 10
    assert not uav.mpc.last_ok
    assert all(math.isfinite(c) for c in (*uav.position, *uav.velocity))
    assert uav.position[0] > 2.0  # kept flying the old plan
    uav.advance(10.0)
    assert uav.mpc.last_ok
    assert math.dist(uav.position, (10.0, 0.0, 5.0)) < 0.05


def test_same_seed_same_calls_bit_identical() -> None:
    wind = WindParams(steady=(1.0, 2.0, 0.0), gust_std=0.8)
    runs = []
    for seed in (5, 5, 6):
        uav = MultirotorVehicle(FlightParams(wind=wind), HOVER, seed)
        trace = []
        for k in range(30):
            uav.fly_to((0.3 * k, 0.1 * k, 5.0))
            uav.advance(0.1)
            trace.append((uav.position, uav.velocity, uav.attitude))
        runs.append(trace)
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_swarm_loop_use_tracks_a_moving_goal_smoothly() -> None:
    # What Algorithm 1 does: every 0.1 s a goal 0.3 m ahead of the current position.
    uav = MultirotorVehicle(FlightParams(), HOVER, 1)
    speeds, accs = [], []
    for k in range(200):
        heading = 0.01 * k
        p = uav.position
        uav.fly_to((p[0] + 0.3 * math.cos(heading), p[1] + 0.3 * math.sin(heading), 5.0))
        uav.advance(0.1)
        speeds.append(norm(uav.velocity))
        accs.append(norm(uav.acceleration))
    assert uav.mpc.failures == 0
    assert min(speeds[50:]) > 0.1
    assert max(speeds[50:]) - min(speeds[50:]) < 0.05  # steady, no stop-and-go
    assert max(accs) < 1.1 * PRESETS["medium"][0].a_max
    assert abs(uav.position[2] - 5.0) < 0.02


def test_exposed_state_is_consistent() -> None:
    uav = MultirotorVehicle(FlightParams(), (1.0, 2.0, 3.0), 1)
    assert uav.position == (1.0, 2.0, 3.0)
    assert uav.velocity == (0.0, 0.0, 0.0)
    assert uav.goal == (1.0, 2.0, 3.0)
    r = uav.attitude
    assert r == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    uav.advance(0.5)
    assert uav.time == pytest.approx(0.5)
    assert uav.steps == 100


def test_bad_calls_raise_value_error() -> None:
    uav = MultirotorVehicle(FlightParams(), HOVER, 1)
    with pytest.raises(ValueError, match="duration: must be a non-negative multiple"):
        uav.advance(0.0123)
    with pytest.raises(ValueError, match="target: must be finite"):
        uav.fly_to((math.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match="position: must be finite"):
        MultirotorVehicle(FlightParams(), (0.0, math.inf, 0.0), 1)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"preset": "warp"}, "preset: must be one of 'slow', 'medium', 'fast', got 'warp'"),
        ({"physics_rate_hz": -1.0}, "physics_rate_hz: must be > 0, got -1.0"),
        ({"mpc_rate_hz": 30.0}, "mpc_rate_hz: must divide physics_rate_hz"),
    ],
)
def test_flight_params_validate(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        FlightParams(**kwargs)  # type: ignore[arg-type]


# Velocity feed-forward: the swarm loop's fly_to(p + v_new, velocity=v_new / 0.1) every 0.1 s.


Sample = tuple[float, Vec3, Vec3, Vec3]


def follow(uav: MultirotorVehicle, velocities: list[Vec3]) -> list[Sample]:
    """Drive a setpoint that moves at ``velocities[k]`` during loop k (10 Hz refresh); returns
    (time, setpoint now, true position, true velocity) after every loop."""
    setpoint = uav.position
    trace = []
    for v in velocities:
        uav.fly_to(setpoint, velocity=v)
        setpoint = (setpoint[0] + 0.1 * v[0], setpoint[1] + 0.1 * v[1], setpoint[2] + 0.1 * v[2])
        uav.advance(0.1)
        trace.append((uav.time, setpoint, uav.position, uav.velocity))
    return trace


def test_feedforward_follows_a_3_m_s_setpoint() -> None:
    uav = MultirotorVehicle(FlightParams(), HOVER, 1)
    peak = 0.0
    late_speeds, late_lags = [], []
    trace = follow(uav, [(3.0, 0.0, 0.0)] * 100)
    for t, setpoint, position, velocity in trace:
        speed = norm(velocity)
        peak = max(peak, speed)
        # Starting from hover the setpoint is 2.25 m ahead at best (a_max 2 m/s^2) when the
        # UAV reaches 3 m/s; it catches up at <= v_max and settles at ~5.2 s.
        if t >= 5.5:
            late_speeds.append(speed)
            late_lags.append(math.dist(setpoint, position))
    assert uav.mpc.failures == 0
    assert all(abs(s - 3.0) < 0.05 * 3.0 for s in late_speeds)
    assert max(late_lags) < 0.5
    assert peak <= 1.05 * PRESETS["medium"][0].v_max
    assert abs(uav.position[2] - 5.0) < 0.05
    assert uav.setpoint == pytest.approx(trace[-1][1])  # goal + 0.1 s of feed-forward


def test_feedforward_setpoint_that_slows_and_stops_settles_without_overshoot() -> None:
    uav = MultirotorVehicle(FlightParams(), HOVER, 2)
    # 3 m/s for 6 s (caught up), then slowing at 1 m/s^2 (half the preset's a_max), then held.
    profile = [3.0] * 60 + [3.0 - 0.1 * (k + 1) for k in range(30)] + [0.0] * 60
    trace = follow(uav, [(v, 0.0, 0.0) for v in profile])
    final = trace[-1][1]
    stopped = trace[89][0]
    overshoot = max(position[0] - final[0] for _, _, position, _ in trace)
    last_outside = max(t for t, _, position, _ in trace if math.dist(position, final) > 0.1)
    assert overshoot < 0.3
    assert last_outside - stopped < 2.0
    assert math.dist(uav.position, final) < 0.05


def test_feedforward_abrupt_stop_brakes_at_the_limits() -> None:
    # 3 m/s, then velocity 0 at once: no vehicle can stop within 0.3 m, the braking distance
    # at a_max = 2 m/s^2 alone is 2.25 m. It must brake, come back and settle.
    uav = MultirotorVehicle(FlightParams(), HOVER, 2)
    trace = follow(uav, [(3.0, 0.0, 0.0)] * 60 + [(0.0, 0.0, 0.0)] * 100)
    final = trace[-1][1]
    overshoot = max(position[0] - final[0] for _, _, position, _ in trace)
    last_outside = max(t for t, _, position, _ in trace if math.dist(position, final) > 0.1)
    assert 2.0 < overshoot < 3.5
    assert last_outside - 6.0 < 8.0
    assert math.dist(uav.position, final) < 0.05
    assert uav.mpc.failures == 0


def test_stale_feedforward_command_stops_after_the_timeout() -> None:
    uav = MultirotorVehicle(FlightParams(), HOVER, 1)
    follow(uav, [(2.0, 0.0, 0.0)] * 50)  # cruising at 2 m/s
    last = uav.goal
    uav.fly_to(last, velocity=(2.0, 0.0, 0.0))
    farthest = 0.0
    for _ in range(150):  # 15 s without a new command
        uav.advance(0.1)
        farthest = max(farthest, uav.position[0] - last[0])
    timeout = uav.params.mpc.feedforward_timeout_s
    held = (last[0] + 2.0 * timeout, last[1], last[2])
    assert uav.setpoint == pytest.approx(held)
    assert math.dist(uav.position, held) < 0.05
    assert farthest < 2.0 * timeout + 2.0  # the held point plus the braking overshoot


def test_fly_to_velocity_must_be_finite() -> None:
    uav = MultirotorVehicle(FlightParams(), HOVER, 1)
    with pytest.raises(ValueError, match="velocity: must be finite"):
        uav.fly_to(HOVER, velocity=(1.0, math.inf, 0.0))
