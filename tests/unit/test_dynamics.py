"""Multirotor dynamics: physics checks against closed forms, signs, saturation, wind, NaN."""

from __future__ import annotations

import math
import statistics

import pytest

from swarmnet.core.dynamics import (
    Multirotor,
    MultirotorParams,
    MultirotorState,
    WindParams,
)
from swarmnet.errors import NumericalError

DT = 0.005


def make(wind: WindParams | None = None, seed: int = 1) -> Multirotor:
    return Multirotor(MultirotorParams(), wind or WindParams(), seed)


def at_rest(body: Multirotor, motor: float) -> None:
    body.reset(
        MultirotorState((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                        (motor,) * 4)
    )  # fmt: skip


def orthonormal_error(r: tuple[tuple[float, ...], ...]) -> float:
    return max(
        abs(sum(r[i][k] * r[j][k] for k in range(3)) - (1.0 if i == j else 0.0))
        for i in range(3)
        for j in range(3)
    )


def test_hover_speed_holds_position_exactly() -> None:
    body = make()
    hover = body.params.hover_motor_speed
    at_rest(body, hover)
    for _ in range(400):
        body.step((hover,) * 4, DT)
    assert abs(body.vz) < 1e-9
    assert abs(body.pz - 10.0) < 1e-9


def test_vertical_acceleration_matches_thrust_over_weight() -> None:
    body = make()
    p = body.params
    w = 900.0
    at_rest(body, w)
    body.step((w,) * 4, DT)
    expected = 4.0 * p.thrust_coefficient * w * w / p.mass - p.gravity
    # Drag is O(v^2) = O(dt^2) over one step, so the first step is the closed form.
    assert body.vz / DT == pytest.approx(expected, rel=1e-3)
    assert body.pz - 10.0 == pytest.approx(0.5 * expected * DT * DT, rel=1e-3)


def test_motor_lag_is_first_order() -> None:
    body = make()
    tau = body.params.motor_time_constant
    at_rest(body, 500.0)
    steps = round(tau / DT)
    for _ in range(steps):
        body.step((900.0,) * 4, DT)
    # After one time constant a first-order lag covers 1 - 1/e of the step.
    assert body.motors[0] == pytest.approx(500.0 + 400.0 * (1.0 - math.exp(-1.0)), rel=1e-9)


def test_motor_commands_saturate() -> None:
    body = make()
    at_rest(body, 700.0)
    for _ in range(200):
        body.step((1e5, -50.0, 1e5, -50.0), DT)
    p = body.params
    assert body.motors[0] == pytest.approx(p.motor_speed_max)
    assert body.motors[1] == pytest.approx(p.motor_speed_min)


@pytest.mark.parametrize(
    ("faster", "axis", "sign"),
    [
        ((1, 2), "wx", 1.0),  # left motors (y > 0) faster: roll right-side down, +x rate
        ((0, 2), "wy", -1.0),  # front motors faster: nose up, which is -y rate in FLU
        ((2, 3), "wz", 1.0),  # CW motors faster: reaction torque +z
    ],
)
def test_torque_signs(faster: tuple[int, int], axis: str, sign: float) -> None:
    body = make()
    hover = body.params.hover_motor_speed
    at_rest(body, hover)
    cmd = tuple(hover + (20.0 if i in faster else -20.0) for i in range(4))
    for _ in range(10):
        body.step(cmd, DT)  # type: ignore[arg-type]
    rates = {"wx": body.wx, "wy": body.wy, "wz": body.wz}
    assert rates[axis] * sign > 1e-3
    others = [abs(v) for k, v in rates.items() if k != axis]
    assert max(others) < 1e-9


def test_attitude_stays_normalised_while_tumbling() -> None:
    body = make()
    body.reset(
        MultirotorState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (7.0, -5.0, 11.0),
                        (700.0, 710.0, 690.0, 705.0))
    )  # fmt: skip
    for _ in range(2000):
        body.step((700.0, 710.0, 690.0, 705.0), DT)
    q = body.state().quaternion
    assert math.sqrt(sum(c * c for c in q)) == pytest.approx(1.0, abs=1e-12)
    assert orthonormal_error(body.rotation()) < 1e-12


def test_torque_free_spin_conserves_angular_momentum() -> None:
    # With equal motors there is no torque: |J w| is conserved (RK4 error only).
    body = make()
    hover = body.params.hover_motor_speed
    body.reset(
        MultirotorState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (2.0, 0.3, 1.0),
                        (hover,) * 4)
    )  # fmt: skip
    jx, jy, jz = body.params.inertia

    def momentum() -> float:
        return math.sqrt((jx * body.wx) ** 2 + (jy * body.wy) ** 2 + (jz * body.wz) ** 2)

    before = momentum()
    for _ in range(1000):
        body.step((hover,) * 4, DT)
    assert momentum() == pytest.approx(before, rel=1e-6)
    assert abs(body.wy) > 0.3  # the intermediate-axis coupling actually moved the rates


def test_wind_pushes_a_hovering_vehicle_downwind() -> None:
    body = make(WindParams(steady=(3.0, 0.0, 0.0)))
    hover = body.params.hover_motor_speed
    at_rest(body, hover)
    for _ in range(200):
        body.step((hover,) * 4, DT)
    assert body.vx > 0.1
    assert abs(body.vy) < 1e-9


def test_gusts_are_seeded_and_have_the_configured_spread() -> None:
    wind = WindParams(gust_std=1.0, gust_time_constant=0.5)
    a, b, c = make(wind, 7), make(wind, 7), make(wind, 8)
    hover = a.params.hover_motor_speed
    samples = []
    for _ in range(20000):
        for body in (a, b, c):
            body.step((hover,) * 4, DT)
        samples.append(a.gust[0])
    assert a.state() == b.state()
    assert a.gust != c.gust
    assert 0.8 < statistics.pstdev(samples) < 1.2


def test_non_finite_state_raises_numerical_error() -> None:
    body = make()
    with pytest.raises(NumericalError, match="non-finite"):
        body.step((math.nan,) * 4, DT)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("mass", -1.0, "mass: must be a finite number > 0, got -1.0"),
        ("motor_time_constant", 0.0, "motor_time_constant: must be a finite number > 0, got 0.0"),
        ("drag_xy", -0.1, "drag_xy: must be a finite number >= 0, got -0.1"),
        ("motor_speed_min", 2000.0, "motor_speed_min: must be < motor_speed_max"),
        ("motor_speed_max", 300.0, "motor_speed_max: 4 motors give"),
    ],
)
def test_params_validate(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        MultirotorParams(**{field: value})  # type: ignore[arg-type]


def test_wind_params_validate() -> None:
    with pytest.raises(ValueError, match="gust_std: must be a finite number >= 0, got -1"):
        WindParams(gust_std=-1.0)
    with pytest.raises(ValueError, match="steady.y: must be finite"):
        WindParams(steady=(0.0, math.inf, 0.0))
