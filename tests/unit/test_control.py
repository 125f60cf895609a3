"""SE(3) controller: equilibrium, mixer round trip, saturation priorities, tilt limit, recovery."""

from __future__ import annotations

import math

import pytest

from swarmnet.core.control import ControlParams, GeometricController
from swarmnet.core.dynamics import Multirotor, MultirotorParams, MultirotorState, WindParams
from swarmnet.core.types import Vec3

DT = 0.005
ZERO: Vec3 = (0.0, 0.0, 0.0)


def setup(
    state: MultirotorState | None = None, control: ControlParams | None = None
) -> tuple[Multirotor, GeometricController]:
    params = MultirotorParams()
    body = Multirotor(params, WindParams(), 1)
    hover = params.hover_motor_speed
    body.reset(
        state or MultirotorState((0.0, 0.0, 5.0), ZERO, (1.0, 0.0, 0.0, 0.0), ZERO, (hover,) * 4)
    )
    return body, GeometricController(control or ControlParams(), params)


def tilt(body: Multirotor) -> float:
    return math.acos(max(-1.0, min(1.0, body.rotation()[2][2])))


def fly(body: Multirotor, ctrl: GeometricController, target: Vec3, seconds: float) -> float:
    """Fly towards a fixed target; returns the largest tilt seen."""
    worst = 0.0
    for _ in range(round(seconds / DT)):
        body.step(ctrl.update(body, (target, ZERO, ZERO, ZERO), 0.0, DT), DT)
        worst = max(worst, tilt(body))
    return worst


def test_hover_equilibrium_commands_hover_speed() -> None:
    body, ctrl = setup()
    cmd = ctrl.update(body, ((0.0, 0.0, 5.0), ZERO, ZERO, ZERO), 0.0, DT)
    hover = body.params.hover_motor_speed
    assert all(c == pytest.approx(hover, rel=1e-12) for c in cmd)


def test_mixer_reproduces_a_feasible_wrench() -> None:
    body, ctrl = setup()
    wanted = (21.0, 0.3, -0.2, 0.05)
    speeds = ctrl.mix(*wanted)
    got = body._wrench(speeds)
    assert got == pytest.approx(wanted, abs=1e-9)


def test_saturation_keeps_roll_pitch_and_sacrifices_yaw() -> None:
    body, ctrl = setup()
    p = body.params
    thrust, mx, my, mz = p.mass * p.gravity, 0.8, -0.6, 5.0  # yaw far beyond authority
    speeds = ctrl.mix(thrust, mx, my, mz)
    assert all(p.motor_speed_min - 1e-9 <= s <= p.motor_speed_max + 1e-9 for s in speeds)
    got = body._wrench(speeds)
    assert got[1] == pytest.approx(mx, rel=1e-9)
    assert got[2] == pytest.approx(my, rel=1e-9)
    assert got[0] == pytest.approx(thrust, rel=1e-9)
    assert 0.0 < got[3] < mz


def test_saturation_shifts_thrust_before_giving_up_attitude() -> None:
    body, ctrl = setup()
    p = body.params
    speeds = ctrl.mix(4.0 * p.thrust_max, 1.0, 0.0, 0.0)  # full thrust plus a roll demand
    got = body._wrench(speeds)
    assert got[1] == pytest.approx(1.0, rel=1e-9)
    assert got[0] < 4.0 * p.thrust_max


def test_far_target_respects_tilt_limit_and_holds_altitude() -> None:
    body, ctrl = setup()
    worst = 0.0
    lowest = body.pz
    for _ in range(round(3.0 / DT)):
        body.step(ctrl.update(body, ((100.0, 0.0, 5.0), ZERO, ZERO, ZERO), 0.0, DT), DT)
        worst = max(worst, tilt(body))
        lowest = min(lowest, body.pz)
    assert worst < ctrl.params.max_tilt + 0.05
    assert worst > 0.5 * ctrl.params.max_tilt  # it did lean into the move
    assert lowest > 4.5


def test_recovers_from_a_steep_tumbling_attitude() -> None:
    half = math.radians(70.0) / 2.0
    hover = MultirotorParams().hover_motor_speed
    state = MultirotorState(
        (0.0, 0.0, 20.0), (1.0, -1.0, 0.0), (math.cos(half), math.sin(half), 0.0, 0.0),
        (3.0, -2.0, 1.0), (hover,) * 4,
    )  # fmt: skip
    body, ctrl = setup(state)
    fly(body, ctrl, (0.0, 0.0, 20.0), 0.2)
    assert tilt(body) < ctrl.params.max_tilt  # 70 deg back inside the tilt limit in 0.2 s
    lowest = body.pz
    for _ in range(15):
        fly(body, ctrl, (0.0, 0.0, 20.0), 0.1)
        lowest = min(lowest, body.pz)
    assert lowest > 19.0
    fly(body, ctrl, (0.0, 0.0, 20.0), 6.0)
    err = math.dist((body.px, body.py, body.pz), (0.0, 0.0, 20.0))
    assert err < 0.05


def test_yaw_reference_is_tracked() -> None:
    body, ctrl = setup()
    for _ in range(round(4.0 / DT)):
        body.step(ctrl.update(body, ((0.0, 0.0, 5.0), ZERO, ZERO, ZERO), 1.0, DT), DT)
    r = body.rotation()
    assert math.atan2(r[1][0], r[0][0]) == pytest.approx(1.0, abs=0.02)


def test_integral_removes_steady_wind_offset() -> None:
    params = MultirotorParams()
    body = Multirotor(params, WindParams(steady=(5.0, 0.0, 0.0)), 1)
    hover = params.hover_motor_speed
    body.reset(MultirotorState((0.0, 0.0, 5.0), ZERO, (1.0, 0.0, 0.0, 0.0), ZERO, (hover,) * 4))
    ctrl = GeometricController(ControlParams(), params)
    fly(body, ctrl, (0.0, 0.0, 5.0), 20.0)
    assert abs(body.px) < 0.01
    no_i = GeometricController(ControlParams(ki_xy=0.0, ki_z=0.0), params)
    body.reset(MultirotorState((0.0, 0.0, 5.0), ZERO, (1.0, 0.0, 0.0, 0.0), ZERO, (hover,) * 4))
    fly(body, no_i, (0.0, 0.0, 5.0), 20.0)
    assert body.px > 0.1  # without it the wind drag leaves a visible offset


def test_params_validate() -> None:
    with pytest.raises(ValueError, match="kp_xy: must be > 0, got -1"):
        ControlParams(kp_xy=-1.0)
    with pytest.raises(ValueError, match="max_tilt: must be in"):
        ControlParams(max_tilt=2.0)
    with pytest.raises(ValueError, match="ki_z: must be >= 0"):
        ControlParams(ki_z=-0.5)
