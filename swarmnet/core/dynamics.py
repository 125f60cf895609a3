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
(DESIGN §5), and one simulated UAV steps this 200 times per simulated second.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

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
        w, x, y, z = self.qw, self.qx, self.qy, self.qz
        return (
            (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
            (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
            (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
        )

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

    def step(self, motor_commands: tuple[float, float, float, float], dt: float) -> None:
        """Advance by ``dt`` seconds with the given motor speed commands (rad/s, saturated)."""
        if dt != self._cached_dt:
            self._prepare(dt)
        p = self.params
        lo, hi = p.motor_speed_min, p.motor_speed_max
        c0, c1, c2, c3 = motor_commands
        # min(max(c, lo), hi) as Python's min and max decide it (lo < hi), without the calls.
        c0 = lo if lo > c0 else (hi if hi < c0 else c0)
        c1 = lo if lo > c1 else (hi if hi < c1 else c1)
        c2 = lo if lo > c2 else (hi if hi < c2 else c2)
        c3 = lo if lo > c3 else (hi if hi < c3 else c3)
        s0, s1, s2, s3 = self.motors
        lh, lf = self._lag_half, self._lag_full
        m_half = (c0 + (s0 - c0) * lh, c1 + (s1 - c1) * lh, c2 + (s2 - c2) * lh,
                  c3 + (s3 - c3) * lh)  # fmt: skip
        m_end = (c0 + (s0 - c0) * lf, c1 + (s1 - c1) * lf, c2 + (s2 - c2) * lf,
                 c3 + (s3 - c3) * lf)  # fmt: skip
        inv_m = 1.0 / p.mass
        cxy, cz, g = p.drag_xy * inv_m, p.drag_z * inv_m, p.gravity
        jx, jy, jz = p.inertia
        ax_, ay_, az_ = (jy - jz) / jx, (jz - jx) / jy, (jx - jy) / jz

        k, arm, yaw = p.thrust_coefficient, self._arm_xy, self._yaw_ratio

        def forcing(m: tuple[float, float, float, float]) -> tuple[float, ...]:
            """(f, 2 f, angular accelerations from the torques) of the wrench of ``m``: the
            operations of ``_wrench`` followed by the divisions, in one call."""
            t0, t1, t2, t3 = k * m[0] * m[0], k * m[1] * m[1], k * m[2] * m[2], k * m[3] * m[3]
            f = (t0 + t1 + t2 + t3) * inv_m
            return (
                f,
                f * 2.0,
                arm * (-t0 + t1 + t2 - t3) / jx,
                arm * (-t0 + t1 - t2 + t3) / jy,
                yaw * (-t0 - t1 + t2 + t3) / jz,
            )

        w0, wh, w1 = forcing(self.motors), forcing(m_half), forcing(m_end)
        steady, gust = self.wind_params.steady, self.gust  # self.wind(), without the call
        wind_x, wind_y, wind_z = steady[0] + gust[0], steady[1] + gust[1], steady[2] + gust[2]

        def deriv(
            vx: float, vy: float, vz: float, qw: float, qx: float, qy: float, qz: float,
            wx: float, wy: float, wz: float, wr: tuple[float, ...],
        ) -> tuple[float, ...]:  # fmt: skip
            # The same operations as written in full: f * 2.0 * (...) - cxy * speed * r, ...
            f, f2, tx, ty, tz = wr
            rx, ry, rz = vx - wind_x, vy - wind_y, vz - wind_z
            speed = math.sqrt(rx * rx + ry * ry + rz * rz)
            drag = cxy * speed
            return (
                f2 * (qx * qz + qw * qy) - drag * rx,
                f2 * (qy * qz - qw * qx) - drag * ry,
                f * (1.0 - 2.0 * (qx * qx + qy * qy)) - cz * speed * rz - g,
                -0.5 * (qx * wx + qy * wy + qz * wz),
                0.5 * (qw * wx + qy * wz - qz * wy),
                0.5 * (qw * wy + qz * wx - qx * wz),
                0.5 * (qw * wz + qx * wy - qy * wx),
                tx + ax_ * wy * wz,
                ty + ay_ * wz * wx,
                tz + az_ * wx * wy,
            )

        vx, vy, vz = self.vx, self.vy, self.vz
        qw, qx, qy, qz = self.qw, self.qx, self.qy, self.qz
        wx, wy, wz = self.wx, self.wy, self.wz
        h2, h6 = 0.5 * dt, dt / 6.0
        # Unrolled RK4: generator expressions over the 10 states cost ~40% more per step.
        a1, b1, c1, d1, e1, f1, g1, i1, j1, l1 = deriv(vx, vy, vz, qw, qx, qy, qz, wx, wy, wz, w0)
        a2, b2, c2, d2, e2, f2, g2, i2, j2, l2 = deriv(
            vx + h2 * a1, vy + h2 * b1, vz + h2 * c1, qw + h2 * d1, qx + h2 * e1,
            qy + h2 * f1, qz + h2 * g1, wx + h2 * i1, wy + h2 * j1, wz + h2 * l1, wh,
        )  # fmt: skip
        a3, b3, c3, d3, e3, f3, g3, i3, j3, l3 = deriv(
            vx + h2 * a2, vy + h2 * b2, vz + h2 * c2, qw + h2 * d2, qx + h2 * e2,
            qy + h2 * f2, qz + h2 * g2, wx + h2 * i2, wy + h2 * j2, wz + h2 * l2, wh,
        )  # fmt: skip
        a4, b4, c4, d4, e4, f4, g4, i4, j4, l4 = deriv(
            vx + dt * a3, vy + dt * b3, vz + dt * c3, qw + dt * d3, qx + dt * e3,
            qy + dt * f3, qz + dt * g3, wx + dt * i3, wy + dt * j3, wz + dt * l3, w1,
        )  # fmt: skip
        # Position integrates the stage velocities v, v+h/2 k1, v+h/2 k2, v+h k3.
        self.px += dt * vx + h6 * dt * (a1 + a2 + a3)
        self.py += dt * vy + h6 * dt * (b1 + b2 + b3)
        self.pz += dt * vz + h6 * dt * (c1 + c2 + c3)
        self.vx = vx + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        self.vy = vy + h6 * (b1 + 2.0 * (b2 + b3) + b4)
        self.vz = vz + h6 * (c1 + 2.0 * (c2 + c3) + c4)
        qw += h6 * (d1 + 2.0 * (d2 + d3) + d4)
        qx += h6 * (e1 + 2.0 * (e2 + e3) + e4)
        qy += h6 * (f1 + 2.0 * (f2 + f3) + f4)
        qz += h6 * (g1 + 2.0 * (g2 + g3) + g4)
        self.wx = wx + h6 * (i1 + 2.0 * (i2 + i3) + i4)
        self.wy = wy + h6 * (j1 + 2.0 * (j2 + j3) + j4)
        self.wz = wz + h6 * (l1 + 2.0 * (l2 + l3) + l4)
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        self.qw, self.qx, self.qy, self.qz = qw * n, qx * n, qy * n, qz * n
        self.motors = m_end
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
