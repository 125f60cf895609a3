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


class GeometricController:
    """Computes motor speed commands for a :class:`Multirotor` following a reference."""

    def __init__(self, params: ControlParams, vehicle: MultirotorParams) -> None:
        self.params = params
        self.vehicle = vehicle
        jx, jy, jz = vehicle.inertia
        wa, za = params.attitude_frequency, params.attitude_damping
        wy, zy = params.yaw_frequency, params.yaw_damping
        self._kr = (jx * wa * wa, jy * wa * wa, jz * wy * wy)
        self._kw = (jx * 2.0 * za * wa, jy * 2.0 * za * wa, jz * 2.0 * zy * wy)
        self._tan_tilt = math.tan(params.max_tilt)
        self._arm = vehicle.arm_length * math.sqrt(0.5)
        self._yaw_ratio = vehicle.torque_coefficient / vehicle.thrust_coefficient
        # Per-call constants, looked up once (update runs every physics step).
        self._lim_xy = params.integral_limit / params.ki_xy if params.ki_xy > 0.0 else 0.0
        self._lim_z = params.integral_limit / params.ki_z if params.ki_z > 0.0 else 0.0
        self._fz_min = 0.2 * vehicle.mass * vehicle.gravity
        self._yaw_ref, self._yaw_sign = 0.0, 1.0  # the sign tells -0.0 (sin -0.0 = -0.0)
        self._yaw_cs = (math.cos(0.0), math.sin(0.0))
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
        c, vp = self.params, self.vehicle
        p_ref, v_ref, a_ref, j_ref = reference
        m, g = vp.mass, vp.gravity
        ex, ey, ez = body.px - p_ref[0], body.py - p_ref[1], body.pz - p_ref[2]
        evx, evy, evz = body.vx - v_ref[0], body.vy - v_ref[1], body.vz - v_ref[2]

        # Integral with clamping anti-windup: the state itself is bounded so that ki*I <= limit.
        ix, iy, iz = self.integral
        zone = c.integral_zone
        if c.ki_xy > 0.0:
            lim = self._lim_xy
            # min(max(x, -lim), lim) as Python's min and max decide it, without the calls.
            if abs(ex) < zone:
                ix += ex * dt
                ix = -lim if -lim > ix else (lim if lim < ix else ix)
            if abs(ey) < zone:
                iy += ey * dt
                iy = -lim if -lim > iy else (lim if lim < iy else iy)
        if c.ki_z > 0.0 and abs(ez) < zone:
            lim = self._lim_z
            iz += ez * dt
            iz = -lim if -lim > iz else (lim if lim < iz else iz)
        self.integral = (ix, iy, iz)

        lead = c.jerk_lead
        ffx, ffy, ffz = (
            a_ref[0] + lead * j_ref[0],
            a_ref[1] + lead * j_ref[1],
            a_ref[2] + lead * j_ref[2],
        )
        if c.drag_feedforward:
            speed = math.sqrt(v_ref[0] ** 2 + v_ref[1] ** 2 + v_ref[2] ** 2)
            ffx += vp.drag_xy * speed * v_ref[0] / m
            ffy += vp.drag_xy * speed * v_ref[1] / m
            ffz += vp.drag_z * speed * v_ref[2] / m
        fx = m * (ffx - c.kp_xy * ex - c.kv_xy * evx - c.ki_xy * ix)
        fy = m * (ffy - c.kp_xy * ey - c.kv_xy * evy - c.ki_xy * iy)
        fz = m * (ffz + g - c.kp_z * ez - c.kv_z * evz - c.ki_z * iz)

        # Tilt limit: keep the vertical component (altitude first), shorten the horizontal one.
        if self._fz_min > fz:  # fz = max(fz, fz_min)
            fz = self._fz_min
        fh = math.sqrt(fx * fx + fy * fy)
        fh_max = fz * self._tan_tilt
        if fh > fh_max:
            fx, fy = fx * fh_max / fh, fy * fh_max / fh
        fn = math.sqrt(fx * fx + fy * fy + fz * fz)
        b3x, b3y, b3z = fx / fn, fy / fn, fz / fn

        # Desired frame: b3 from the force, b1 as close to the yaw heading as b3 allows.
        if yaw_ref != self._yaw_ref or math.copysign(1.0, yaw_ref) != self._yaw_sign:
            self._yaw_ref, self._yaw_sign = yaw_ref, math.copysign(1.0, yaw_ref)
            self._yaw_cs = (math.cos(yaw_ref), math.sin(yaw_ref))
        cy, sy = self._yaw_cs
        b2x, b2y, b2z = b3y * 0.0 - b3z * sy, b3z * cy - b3x * 0.0, b3x * sy - b3y * cy
        n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
        b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x

        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = body.rotation()
        thrust = fx * r02 + fy * r12 + fz * r22
        # E = Rd^T R; e_R = vee(E - E^T) / 2, E[i][j] = (column i of Rd) . (column j of R).
        e_21 = b3x * r01 + b3y * r11 + b3z * r21
        e_12 = b2x * r02 + b2y * r12 + b2z * r22
        e_02 = b1x * r02 + b1y * r12 + b1z * r22
        e_20 = b3x * r00 + b3y * r10 + b3z * r20
        e_10 = b2x * r00 + b2y * r10 + b2z * r20
        e_01 = b1x * r01 + b1y * r11 + b1z * r21
        erx, ery, erz = 0.5 * (e_21 - e_12), 0.5 * (e_02 - e_20), 0.5 * (e_10 - e_01)
        jx, jy, jz = vp.inertia
        wx, wy, wz = body.wx, body.wy, body.wz
        kr, kw = self._kr, self._kw
        mx = -kr[0] * erx - kw[0] * wx + (jz - jy) * wy * wz
        my = -kr[1] * ery - kw[1] * wy + (jx - jz) * wz * wx
        mz = -kr[2] * erz - kw[2] * wz + (jy - jx) * wx * wy
        return self.mix(thrust, mx, my, mz)

    def mix(
        self, thrust: float, mx: float, my: float, mz: float
    ) -> tuple[float, float, float, float]:
        """Motor speeds for a wrench, desaturated: roll/pitch, then thrust, then yaw."""
        vp = self.vehicle
        t_lo, t_hi = vp.thrust_min, vp.thrust_max
        # Inverse of the allocation in dynamics.Multirotor._wrench (same motor order).
        rx, ry, rz = mx / (4.0 * self._arm), my / (4.0 * self._arm), mz / (4.0 * self._yaw_ratio)
        rp = (-rx - ry, rx + ry, rx - ry, -rx + ry)
        yw = (-rz, -rz, rz, rz)
        spread = max(rp) - min(rp)
        if spread > t_hi - t_lo:
            k = (t_hi - t_lo) / spread
            rp = (rp[0] * k, rp[1] * k, rp[2] * k, rp[3] * k)
        base = min(max(thrust / 4.0, t_lo - min(rp)), t_hi - max(rp))
        # Largest yaw share s in [0, 1] keeping every motor inside its band.
        s = 1.0
        for r, y in zip(rp, yw, strict=True):
            t = base + r
            if y > 0.0 and t + y > t_hi:
                s = min(s, (t_hi - t) / y)
            elif y < 0.0 and t + y < t_lo:
                s = min(s, (t_lo - t) / y)
        s = max(s, 0.0)
        self.last_thrust = 4.0 * base
        inv_k = 1.0 / vp.thrust_coefficient
        # max(t, t_lo) written as Python's max decides it (t unless t_lo > t): no call.
        t0, t1 = base + rp[0] + s * yw[0], base + rp[1] + s * yw[1]
        t2, t3 = base + rp[2] + s * yw[2], base + rp[3] + s * yw[3]
        return (
            math.sqrt((t_lo if t_lo > t0 else t0) * inv_k),
            math.sqrt((t_lo if t_lo > t1 else t1) * inv_k),
            math.sqrt((t_lo if t_lo > t2 else t2) * inv_k),
            math.sqrt((t_lo if t_lo > t3 else t3) * inv_k),
        )
