"""Multirotor rigid-body dynamics: a quad-X with motor lag, quadratic drag and seeded wind.

Frames: world ENU-like (z up, gravity along -z), body FLU (x forward, y left, z up). The
attitude is a unit quaternion ``(w, x, y, z)`` rotating body vectors into the world frame,
re-normalised after every step, so the rotation matrix built from it is orthonormal to
machine precision.

Motor ``i`` sits at ``MOTOR_LAYOUT[i]`` and produces thrust ``k_f * omega_i**2`` along body z
and a reaction torque ``spin_i * k_m * omega_i**2`` about body z. Motor speeds follow the
command through a first-order lag that is integrated *exactly* (it is linear), so RK4 only
carries the 13 rigid-body states and needs forces at just three instants per step.

Everything is plain floats on purpose: numpy on 3-vectors costs ~10x more per step here
(DESIGN §5), and one simulated UAV steps this 200 times per simulated second. The step's
arithmetic is ``swarmnet.core.flight_kernel.rotor_step`` (which ``swarm sim`` also runs
compiled).
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from swarmnet.core.flight_kernel import Floats, rotation, rotor_step
from swarmnet.core.types import Vec3
from swarmnet.core.validate import finite, non_negative, positive
from swarmnet.errors import NumericalError

# (x, y, spin) per motor in the body frame, unit arm; spin +1 = CW seen from above, whose
# reaction torque on the body is +z. Order: front-right, rear-left, front-left, rear-right.
MOTOR_LAYOUT: tuple[tuple[float, float, float], ...] = (
    (math.sqrt(0.5), -math.sqrt(0.5), -1.0),
    (-math.sqrt(0.5), math.sqrt(0.5), -1.0),
    (math.sqrt(0.5), math.sqrt(0.5), 1.0),
    (-math.sqrt(0.5), -math.sqrt(0.5), 1.0),
)


@dataclass(frozen=True)
class MultirotorParams:
    """Physical parameters; defaults are a ~2 kg F450/F550-class quad (thrust/weight ~2.1)."""

    mass: float = 2.0  # kg
    inertia: Vec3 = (0.03, 0.03, 0.05)  # kg m^2, principal axes = body axes
    arm_length: float = 0.225  # m, centre to motor
    thrust_coefficient: float = 8.5e-6  # N / (rad/s)^2
    torque_coefficient: float = 1.4e-7  # N m / (rad/s)^2
    motor_time_constant: float = 0.03  # s
    motor_speed_min: float = 100.0  # rad/s, idle
    motor_speed_max: float = 1100.0  # rad/s
    drag_xy: float = 0.06  # N / (m/s)^2, horizontal quadratic drag
    drag_z: float = 0.10  # N / (m/s)^2, vertical (larger area seen from above)
    gravity: float = 9.81  # m/s^2

    def __post_init__(self) -> None:
        for name in (
            "mass",
            "arm_length",
            "thrust_coefficient",
            "torque_coefficient",
            "motor_time_constant",
            "motor_speed_max",
            "gravity",
        ):
            positive(name, getattr(self, name))
        for axis, value in zip("xyz", self.inertia, strict=True):
            positive(f"inertia.{axis}", value)
        for name in ("motor_speed_min", "drag_xy", "drag_z"):
            non_negative(name, getattr(self, name))
        if self.motor_speed_min >= self.motor_speed_max:
            raise ValueError(
                f"motor_speed_min: must be < motor_speed_max ({self.motor_speed_max}), "
                f"got {self.motor_speed_min}"
            )
        if 4.0 * self.thrust_max <= self.mass * self.gravity:
            raise ValueError(
                f"motor_speed_max: 4 motors give {4.0 * self.thrust_max:.2f} N, "
                f"must exceed the weight {self.mass * self.gravity:.2f} N"
            )

    @property
    def thrust_max(self) -> float:
        """Largest thrust of one motor, N."""
        return self.thrust_coefficient * self.motor_speed_max**2

    @property
    def thrust_min(self) -> float:
        """Idle thrust of one motor, N."""
        return self.thrust_coefficient * self.motor_speed_min**2

    @property
    def hover_motor_speed(self) -> float:
        """Motor speed at which four motors carry the weight, rad/s."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_coefficient))


@dataclass(frozen=True)
class WindParams:
    """Steady wind plus Ornstein-Uhlenbeck gusts (independent per axis, seeded)."""

    steady: Vec3 = (0.0, 0.0, 0.0)  # m/s, world frame
    gust_std: float = 0.0  # m/s, stationary standard deviation per axis; 0 = no gusts
    gust_time_constant: float = 2.0  # s, correlation time of the gusts

    def __post_init__(self) -> None:
        for axis, value in zip("xyz", self.steady, strict=True):
            finite(f"steady.{axis}", value)
        non_negative("gust_std", self.gust_std)
        positive("gust_time_constant", self.gust_time_constant)


def step_constants(
    params: MultirotorParams, wind: WindParams, dt: float
) -> tuple[float, float, float, float]:
    """(motor lag over dt/2, over dt, gust decay, gust kick) of a step of ``dt`` seconds; the
    batch of ``swarmnet.core.batch_dynamics`` uses the same numbers."""
    lag_half = math.exp(-0.5 * dt / params.motor_time_constant)
    phi = math.exp(-dt / wind.gust_time_constant)
    return lag_half, lag_half * lag_half, phi, wind.gust_std * math.sqrt(1.0 - phi**2)


def rotor_constants(params: MultirotorParams, wind: WindParams, dt: float) -> Floats:
    """``swarmnet.core.flight_kernel.rotor_step``'s constants for steps of ``dt`` seconds."""
    lag_half, lag_full, _phi, _kick = step_constants(params, wind, dt)
    inv_m = 1.0 / params.mass
    jx, jy, jz = (float(j) for j in params.inertia)
    return (
        float(params.motor_speed_min), float(params.motor_speed_max), lag_half, lag_full,
        inv_m, params.drag_xy * inv_m, params.drag_z * inv_m, float(params.gravity),
        (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz, float(params.thrust_coefficient),
        params.arm_length * math.sqrt(0.5),
        params.torque_coefficient / params.thrust_coefficient,
        jx, jy, jz, dt, 0.5 * dt, dt / 6.0,
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class MultirotorState:
    """A snapshot of the full state (for tests, resets and recording)."""

    position: Vec3
    velocity: Vec3
    quaternion: tuple[float, float, float, float]  # (w, x, y, z), body -> world
    body_rates: Vec3  # rad/s
    motor_speeds: tuple[float, float, float, float]  # rad/s


class Multirotor:
    """The simulated vehicle. ``step(motor_commands, dt)`` advances it by one RK4 step."""

    def __init__(self, params: MultirotorParams, wind: WindParams, seed: int) -> None:
        self.params = params
        self.wind_params = wind
        self._rng = random.Random(seed)
        self._arm_xy = params.arm_length * math.sqrt(0.5)
        self._yaw_ratio = params.torque_coefficient / params.thrust_coefficient
        self.time = 0.0
        self.gust: Vec3 = (0.0, 0.0, 0.0)
        if wind.gust_std > 0.0:
            # Start the gust process in its stationary distribution, not at rest.
            gauss, std = self._rng.gauss, wind.gust_std
            self.gust = (gauss(0.0, std), gauss(0.0, std), gauss(0.0, std))
        w = params.hover_motor_speed
        self.reset(MultirotorState((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0),
                                   (0.0, 0.0, 0.0), (w, w, w, w)))  # fmt: skip
        self._cached_dt = -1.0
        self._lag_half = self._lag_full = self._gust_phi = self._gust_kick = 0.0
        self.constants: Floats = ()
        """``rotor_constants`` of the last step's dt."""

    def reset(self, state: MultirotorState) -> None:
        """Replace the state (the quaternion is normalised, motor speeds are clipped)."""
        self.px, self.py, self.pz = (float(c) for c in state.position)
        self.vx, self.vy, self.vz = (float(c) for c in state.velocity)
        qw, qx, qy, qz = (float(c) for c in state.quaternion)
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        if not (math.isfinite(n) and n > 0.0):
            raise ValueError(f"quaternion: must be finite and non-zero, got {state.quaternion}")
        self.qw, self.qx, self.qy, self.qz = qw / n, qx / n, qy / n, qz / n
        self.wx, self.wy, self.wz = (float(c) for c in state.body_rates)
        lo, hi = self.params.motor_speed_min, self.params.motor_speed_max
        m = [min(max(float(c), lo), hi) for c in state.motor_speeds]
        self.motors: tuple[float, float, float, float] = (m[0], m[1], m[2], m[3])
        self._check_finite()

    def state(self) -> MultirotorState:
        """The current state as an immutable snapshot."""
        m = self.motors
        return MultirotorState(
            (self.px, self.py, self.pz),
            (self.vx, self.vy, self.vz),
            (self.qw, self.qx, self.qy, self.qz),
            (self.wx, self.wy, self.wz),
            (m[0], m[1], m[2], m[3]),
        )

    def rotation(self) -> tuple[Vec3, Vec3, Vec3]:
        """The attitude as a rotation matrix, row-major: ``R[i][j]``, body -> world."""
        r = rotation(self.qw, self.qx, self.qy, self.qz)
        return (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8])

    def wind(self) -> Vec3:
        """The wind velocity acting during the current step, m/s."""
        s = self.wind_params.steady
        g = self.gust
        return (s[0] + g[0], s[1] + g[1], s[2] + g[2])

    def _wrench(self, m: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """Collective thrust and body torques (N, N m) for motor speeds ``m``."""
        k = self.params.thrust_coefficient
        t0, t1, t2, t3 = k * m[0] * m[0], k * m[1] * m[1], k * m[2] * m[2], k * m[3] * m[3]
        arm, yaw = self._arm_xy, self._yaw_ratio
        # Layout signs from MOTOR_LAYOUT, written out: this runs three times per step.
        return (
            t0 + t1 + t2 + t3,
            arm * (-t0 + t1 + t2 - t3),
            arm * (-t0 + t1 - t2 + t3),
            yaw * (-t0 - t1 + t2 + t3),
        )

    def _prepare(self, dt: float) -> None:
        self._cached_dt = dt
        self._lag_half, self._lag_full, self._gust_phi, self._gust_kick = step_constants(
            self.params, self.wind_params, dt
        )
        self.constants = rotor_constants(self.params, self.wind_params, dt)

    def as_tuple(self) -> Floats:
        """The body as ``swarmnet.core.flight_kernel`` takes it (17 floats)."""
        m = self.motors
        return (self.px, self.py, self.pz, self.vx, self.vy, self.vz, self.qw, self.qx,
                self.qy, self.qz, self.wx, self.wy, self.wz, m[0], m[1], m[2], m[3])  # fmt: skip

    def set_tuple(self, body: Floats) -> None:
        """Take the body back from ``swarmnet.core.flight_kernel`` (17 floats, unchecked)."""
        (self.px, self.py, self.pz, self.vx, self.vy, self.vz, self.qw, self.qx, self.qy,
         self.qz, self.wx, self.wy, self.wz, m0, m1, m2, m3) = body  # fmt: skip
        self.motors = (m0, m1, m2, m3)

    def gust_draws(self, steps: int) -> list[float]:
        """The random draws the next ``steps`` steps make (three a step; none without gusts),
        in the order ``step`` would make them."""
        if self._gust_kick <= 0.0:
            return []
        gauss = self._rng.gauss
        return [gauss() for _ in range(3 * steps)]

    def step(self, motor_commands: tuple[float, float, float, float], dt: float) -> None:
        """Advance by ``dt`` seconds with the given motor speed commands (rad/s, saturated)."""
        if dt != self._cached_dt:
            self._prepare(dt)
        steady, gust = self.wind_params.steady, self.gust  # self.wind(), without the call
        wind = (steady[0] + gust[0], steady[1] + gust[1], steady[2] + gust[2])
        self.set_tuple(rotor_step(self.as_tuple(), motor_commands, wind, self.constants))
        if self._gust_kick > 0.0:
            phi, kick, gauss = self._gust_phi, self._gust_kick, self._rng.gauss
            gx, gy, gz = self.gust
            self.gust = (phi * gx + kick * gauss(), phi * gy + kick * gauss(),
                         phi * gz + kick * gauss())  # fmt: skip
        self.time += dt
        self._check_finite()

    def _check_finite(self) -> None:
        # One isfinite on a sum: any NaN or inf among the terms makes the sum non-finite.
        total = (self.px + self.py + self.pz + self.vx + self.vy + self.vz + self.qw
                 + self.qx + self.qy + self.qz + self.wx + self.wy + self.wz)  # fmt: skip
        if not math.isfinite(total):
            raise NumericalError(
                f"multirotor state became non-finite at t={self.time:.3f} s: "
                f"position=({self.px}, {self.py}, {self.pz}), "
                f"velocity=({self.vx}, {self.vy}, {self.vz}), "
                f"body_rates=({self.wx}, {self.wy}, {self.wz})"
            )
