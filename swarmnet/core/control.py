"""SE(3) geometric controller (Lee, Leok, McClamroch 2010) from a full reference to motor speeds.

Outer loop: a desired force ``F = m (a_ref + g e3 + drag_ff - Kp e_p - Kv e_v - Ki int e_p)``,
with a bounded integral (it removes the steady offset of a constant wind, which the model-based
feed-forward cannot know). The force is tilt-limited before it defines the desired body z axis;
the collective thrust is its projection on the *current* body z axis, as in Lee et al.

Inner loop: ``M = -kR e_R - kW e_W + W x J W`` with ``e_R = vee(Rd^T R - R^T Rd) / 2``; gains are
given as natural frequencies and damping ratios and scaled by the inertia per axis.

Mixing and saturation: per-motor thrusts come from the inverse of the quad-X allocation
matrix. When they do not fit ``[thrust_min, thrust_max]``, roll/pitch torque is kept first
(it is what keeps the vehicle upright), then the collective thrust is shifted as little as
possible, and yaw torque is scaled down last (yaw errors are harmless to a swarm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from swarmnet.core.dynamics import Multirotor, MultirotorParams
from swarmnet.core.flight_kernel import Floats, control, mix
from swarmnet.core.types import Vec3


@dataclass(frozen=True)
class ControlParams:
    """Gains of the SE(3) controller. Position gains are per unit mass (1/s^2, 1/s, 1/s^3)."""

    kp_xy: float = 6.0
    kv_xy: float = 4.5
    ki_xy: float = 1.0
    kp_z: float = 8.0
    kv_z: float = 5.5
    ki_z: float = 1.5
    integral_limit: float = 2.0  # m/s^2, largest acceleration the integral may add per axis
    # Integrate only while the error is small: large errors (recoveries, pushes) are the
    # proportional term's job, and integrating them winds up a bias that unwinds slowly.
    integral_zone: float = 0.3  # m
    attitude_frequency: float = 16.0  # rad/s, roll/pitch loop natural frequency
    attitude_damping: float = 0.8
    yaw_frequency: float = 4.0  # rad/s
    yaw_damping: float = 0.9
    max_tilt: float = 0.6  # rad (~34 deg), limit on the desired thrust direction
    drag_feedforward: bool = True  # add the model's drag at the reference velocity
    # Feed forward the acceleration the reference will have this much later (a + jerk * lead):
    # it compensates the attitude and motor lag, without it the vehicle lags and overshoots.
    jerk_lead: float = 0.08  # s

    def __post_init__(self) -> None:
        for name in (
            "kp_xy", "kv_xy", "kp_z", "kv_z", "attitude_frequency",
            "attitude_damping", "yaw_frequency", "yaw_damping",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        for name in ("ki_xy", "ki_z", "integral_limit", "integral_zone", "jerk_lead"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be >= 0, got {value}")
        if not (0.0 < self.max_tilt < 1.4):
            raise ValueError(f"max_tilt: must be in (0, 1.4) rad, got {self.max_tilt}")


def control_constants(params: ControlParams, vehicle: MultirotorParams, yaw: float) -> Floats:
    """``swarmnet.core.flight_kernel.control``'s constants for a held ``yaw`` heading."""
    c, vp = params, vehicle
    jx, jy, jz = (float(j) for j in vp.inertia)
    wa, za = c.attitude_frequency, c.attitude_damping
    wy, zy = c.yaw_frequency, c.yaw_damping
    kr = (jx * wa * wa, jy * wa * wa, jz * wy * wy)
    kw = (jx * 2.0 * za * wa, jy * 2.0 * za * wa, jz * 2.0 * zy * wy)
    lim_xy = c.integral_limit / c.ki_xy if c.ki_xy > 0.0 else 0.0
    lim_z = c.integral_limit / c.ki_z if c.ki_z > 0.0 else 0.0
    arm = vp.arm_length * math.sqrt(0.5)
    yaw_ratio = vp.torque_coefficient / vp.thrust_coefficient
    # 2.0: the exponent of the drag feed-forward's squares, an argument so that a compiled
    # run keeps libm's pow (see the kernel's docstring).
    return tuple(
        float(x)
        for x in (
            c.integral_zone, c.ki_xy, c.ki_z, lim_xy, lim_z, c.jerk_lead,
            1.0 if c.drag_feedforward else 0.0, vp.drag_xy, vp.drag_z, vp.mass, vp.gravity,
            c.kp_xy, c.kv_xy, c.kp_z, c.kv_z, 0.2 * vp.mass * vp.gravity,
            math.tan(c.max_tilt), math.cos(yaw), math.sin(yaw), 2.0,
            vp.thrust_min, vp.thrust_max, 4.0 * arm, 4.0 * yaw_ratio,
            1.0 / vp.thrust_coefficient,
            -kr[0], -kr[1], -kr[2], kw[0], kw[1], kw[2], jz - jy, jx - jz, jy - jx,
        )
    )  # fmt: skip


class GeometricController:
    """Computes motor speed commands for a :class:`Multirotor` following a reference.

    The arithmetic is ``swarmnet.core.flight_kernel.control`` (and ``mix``), which a
    ``MultirotorVehicle`` calls directly and ``swarm sim`` runs compiled.
    """

    def __init__(self, params: ControlParams, vehicle: MultirotorParams) -> None:
        self.params = params
        self.vehicle = vehicle
        self._yaw_ref, self._yaw_sign = 0.0, 1.0  # the sign tells -0.0 (sin -0.0 = -0.0)
        self.constants = control_constants(params, vehicle, 0.0)
        """``control_constants`` for the last ``yaw_ref``."""
        self.integral: Vec3 = (0.0, 0.0, 0.0)  # integral of the position error, m s
        self.last_thrust = vehicle.mass * vehicle.gravity  # N, collective after saturation

    def update(
        self,
        body: Multirotor,
        reference: tuple[Vec3, Vec3, Vec3, Vec3],
        yaw_ref: float,
        dt: float,
    ) -> tuple[float, float, float, float]:
        """Motor speed commands (rad/s) for the next ``dt`` seconds.

        ``reference`` is (position, velocity, acceleration, jerk) in the world frame.
        """
        if yaw_ref != self._yaw_ref or math.copysign(1.0, yaw_ref) != self._yaw_sign:
            self._yaw_ref, self._yaw_sign = yaw_ref, math.copysign(1.0, yaw_ref)
            self.constants = control_constants(self.params, self.vehicle, yaw_ref)
        p, v, a, j = reference
        ref = (p[0], v[0], a[0], p[1], v[1], a[1], p[2], v[2], a[2])
        out = control(body.as_tuple(), ref, j, self.integral, dt, self.constants)
        self.integral = (out[4], out[5], out[6])
        self.last_thrust = out[7]
        return out[0], out[1], out[2], out[3]

    def mix(
        self, thrust: float, mx: float, my: float, mz: float
    ) -> tuple[float, float, float, float]:
        """Motor speeds for a wrench, desaturated: roll/pitch, then thrust, then yaw."""
        m0, m1, m2, m3, base = mix(thrust, mx, my, mz, self.constants)
        self.last_thrust = 4.0 * base
        return m0, m1, m2, m3
