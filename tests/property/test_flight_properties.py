"""Property: from random initial states towards random feasible targets, the flight stack keeps
the state finite and the attitude orthonormal, and never lets an exception out."""

from __future__ import annotations

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmnet.core.dynamics import MultirotorState, WindParams
from swarmnet.core.flight import FlightParams, MultirotorVehicle

coord = st.floats(-20.0, 20.0, allow_nan=False)
small = st.floats(-3.0, 3.0, allow_nan=False)
unit = st.floats(-1.0, 1.0, allow_nan=False)


@st.composite
def initial_states(draw: st.DrawFn) -> MultirotorState:
    # A random axis and a tilt of up to 60 degrees: recoverable, far from hover.
    axis = (draw(unit), draw(unit), draw(unit))
    n = math.sqrt(sum(c * c for c in axis)) or 1.0
    half = 0.5 * draw(st.floats(0.0, math.radians(60.0)))
    q = (math.cos(half), *(math.sin(half) * c / n for c in axis))
    motor = draw(st.floats(300.0, 1000.0))
    return MultirotorState(
        (draw(coord), draw(coord), draw(st.floats(5.0, 30.0))),
        (draw(small), draw(small), draw(small)),
        (q[0], q[1], q[2], q[3]),
        (draw(small), draw(small), draw(small)),
        (motor,) * 4,
    )


@settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(
    state=initial_states(),
    targets=st.lists(st.tuples(coord, coord, st.floats(2.0, 30.0)), min_size=1, max_size=4),
    preset=st.sampled_from(["slow", "medium", "fast"]),
    gusts=st.floats(0.0, 2.0),
    seed=st.integers(0, 2**31),
)
def test_random_flights_stay_finite_and_orthonormal(
    state: MultirotorState,
    targets: list[tuple[float, float, float]],
    preset: str,
    gusts: float,
    seed: int,
) -> None:
    params = FlightParams(preset=preset, wind=WindParams(steady=(2.0, -1.0, 0.0), gust_std=gusts))
    uav = MultirotorVehicle(params, state.position, seed)
    uav.body.reset(state)
    for target in targets:
        uav.fly_to(target)
        for _ in range(15):  # 1.5 s per target, checked every loop
            uav.advance(0.1)
            values = (*uav.position, *uav.velocity, *uav.acceleration)
            assert all(math.isfinite(c) for c in values)
            r = uav.attitude
            for i in range(3):
                for j in range(3):
                    dot = sum(r[i][k] * r[j][k] for k in range(3))
                    assert abs(dot - (1.0 if i == j else 0.0)) < 1e-9
            det = (
                r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
                - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
                + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0])
            )
            assert abs(det - 1.0) < 1e-9
            ref = uav.reference
            assert all(math.isfinite(c) for vec in ref for c in vec)


@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,
)
@given(
    heading=st.floats(-math.pi, math.pi),
    turn=st.floats(-0.3, 0.3),  # rad/s amplitude: |v| * turn <= 0.9 m/s^2 lateral
    turn_period=st.floats(3.0, 20.0),
    cruise=st.floats(1.0, 3.0),
    climb=st.floats(-0.5, 0.5),
    seed=st.integers(0, 2**31),
)
def test_swarm_like_random_walk_is_tracked_with_feedforward(
    heading: float, turn: float, turn_period: float, cruise: float, climb: float, seed: int
) -> None:
    """The swarm loop's use: p_{k+1} = p_k + v_k * 0.1 with |v_k| <= 3 m/s turning and
    changing speed smoothly, sent as fly_to(p_k, velocity=v_k) at 10 Hz."""
    uav = MultirotorVehicle(FlightParams(wind=WindParams(gust_std=0.5)), (0.0, 0.0, 10.0), seed)
    setpoint = uav.position
    worst = 0.0
    for k in range(100):
        t = 0.1 * k
        heading += 0.1 * turn * math.sin(2.0 * math.pi * t / turn_period)
        ramp = min(0.5 * t, 1.0)  # <= 1.5 m/s^2 from hover, inside the 2 m/s^2 limit
        speed = ramp * cruise * (0.75 + 0.25 * math.cos(0.5 * t))
        v = (speed * math.cos(heading), speed * math.sin(heading), ramp * climb)
        uav.fly_to(setpoint, velocity=v)
        setpoint = (setpoint[0] + 0.1 * v[0], setpoint[1] + 0.1 * v[1], setpoint[2] + 0.1 * v[2])
        uav.advance(0.1)
        values = (*uav.position, *uav.velocity, *uav.acceleration)
        assert all(math.isfinite(c) for c in values)
        worst = max(worst, math.dist(uav.position, setpoint))
    assert worst < 1.0
    assert uav.mpc.failures == 0
