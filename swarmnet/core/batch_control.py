"""``GeometricController.update`` for N vehicles at once, over (rows, N) arrays, bit for bit.

The same floating-point operations in the same order as the scalar controller, per element
(see ``swarmnet.core.batch_dynamics`` for how subtractions become sums of negated products
and why no numpy reduction sums anything). Branches become masks: a value computed where
the scalar code would not compute it is never selected. The one operation numpy does not
round like Python is ``x ** 2`` (libm ``pow``, not ``x * x``): the drag feed-forward's speed
is taken with Python floats, one small loop over the UAVs.
"""

from __future__ import annotations

import math

import numpy as np

from swarmnet.core.control import ControlParams
from swarmnet.core.dynamics import MultirotorParams

# Rows of q (w, x, y, z; + 4: negated) whose products form the rotation matrix:
# off-diagonal r01, r02, r10, r12, r20, r21 = 2 (a + b); diagonal r00, r11, r22 = 1 - 2 (c + d).
_R_LEFT = np.array([1, 1, 1, 2, 1, 2, 0, 0, 0, 0, 0, 0, 2, 1, 1, 3, 3, 2])
_R_RIGHT = np.array([2, 3, 2, 3, 3, 3, 7, 2, 3, 5, 6, 1, 2, 1, 1, 3, 3, 2])
_R_SIGN = np.where(_R_RIGHT >= 4, -1.0, 1.0).reshape(-1, 1)  # a * (-b) == (a * b) * -1
# Columns of R as rows of concat(off-diagonal, diagonal).
_COLUMN = ((6, 2, 4), (0, 7, 5), (1, 3, 8))
# Dot products (rows of concat(F, b1, b2, b3) . columns of R): the collective thrust
# F . R_2, then e_21, e_12, e_02, e_20, e_10, e_01 of E = Rd^T R.
_DOT_LEFT = np.array([r + k for r in (0, 9, 6, 3, 9, 6, 3) for k in range(3)])
_DOT_RIGHT = np.array([i for c in (2, 1, 2, 2, 0, 0, 1) for i in _COLUMN[c]])
_NEXT = np.array([1, 2, 0])
_AFTER = np.array([2, 0, 1])
_ROLL_PITCH_X = np.array([[-1.0], [1.0], [1.0], [-1.0]])
_ROLL_PITCH_Y = np.array([[-1.0], [1.0], [-1.0], [1.0]])
_YAW = np.array([[-1.0], [-1.0], [1.0], [1.0]])


def _column(values: tuple[float, ...]) -> np.ndarray:
    return np.array(values, np.float64).reshape(-1, 1)


class BatchController:
    """The SE(3) controller of N vehicles with equal parameters and yaw reference."""

    def __init__(self, params: ControlParams, vehicle: MultirotorParams, yaw: float) -> None:
        self.params, self.vehicle = params, vehicle
        c, vp = params, vehicle
        jx, jy, jz = vp.inertia
        wa, za = c.attitude_frequency, c.attitude_damping
        wy, zy = c.yaw_frequency, c.yaw_damping
        kr = (jx * wa * wa, jy * wa * wa, jz * wy * wy)
        self._neg_kr = _column((-kr[0], -kr[1], -kr[2]))
        self._kw = _column((jx * 2.0 * za * wa, jy * 2.0 * za * wa, jz * 2.0 * zy * wy))
        self._gyro = _column((jz - jy, jx - jz, jy - jx))
        self._tan_tilt = math.tan(c.max_tilt)
        arm = vp.arm_length * math.sqrt(0.5)
        yaw_ratio = vp.torque_coefficient / vp.thrust_coefficient
        self._mix_scale = _column((4.0 * arm, 4.0 * arm, 4.0 * yaw_ratio))
        enabled = (c.ki_xy > 0.0, c.ki_xy > 0.0, c.ki_z > 0.0)
        self._integrate = _column(enabled).astype(bool)
        limits = tuple(
            c.integral_limit / ki if on else 1.0
            for ki, on in zip((c.ki_xy, c.ki_xy, c.ki_z), enabled, strict=True)
        )
        self._limit, self._neg_limit = _column(limits), _column(tuple(-v for v in limits))
        self._kp = _column((c.kp_xy, c.kp_xy, c.kp_z))
        self._kv = _column((c.kv_xy, c.kv_xy, c.kv_z))
        self._ki = _column((c.ki_xy, c.ki_xy, c.ki_z))
        self._drag = _column((vp.drag_xy, vp.drag_xy, vp.drag_z))
        cy, sy = math.cos(yaw), math.sin(yaw)
        self._heading_a = _column((0.0, cy, sy))
        self._heading_b = _column((sy, 0.0, cy))

    def update(
        self,
        position: np.ndarray,
        state: np.ndarray,
        integral: np.ndarray,
        reference: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(motor commands (4, N), new integral (3, N), collective thrust (N,)).

        ``position`` (3, N), ``state`` (10, N) as in ``BatchDynamics``; ``reference`` is
        (position, velocity, acceleration, jerk), each (3, N).
        """
        c, vp = self.params, self.vehicle
        p_ref, v_ref, a_ref, j_ref = reference
        m, g = vp.mass, vp.gravity
        e = position - p_ref
        ev = state[0:3] - v_ref
        grown = np.minimum(np.maximum(integral + e * dt, self._neg_limit), self._limit)
        integral = np.where((np.abs(e) < c.integral_zone) & self._integrate, grown, integral)

        ff = a_ref + c.jerk_lead * j_ref
        if c.drag_feedforward:
            vx, vy, vz = v_ref.tolist()
            speed = np.array(
                [math.sqrt(a**2 + b**2 + d**2) for a, b, d in zip(vx, vy, vz, strict=True)]
            )
            ff = ff + ((self._drag * speed) * v_ref) / m
        ff[2] += g
        f = m * (((ff - self._kp * e) - self._kv * ev) - self._ki * integral)

        f[2] = np.maximum(f[2], 0.2 * m * g)
        ff2 = f * f
        fh = np.sqrt(ff2[0] + ff2[1])
        fh_max = f[2] * self._tan_tilt
        over = fh > fh_max
        if over.any():
            np.divide(f[0:2] * fh_max, fh, out=f[0:2], where=over)
            ff2 = f * f
        b3 = f / np.sqrt((ff2[0] + ff2[1]) + ff2[2])

        b2 = b3.take(_NEXT, 0) * self._heading_a - b3.take(_AFTER, 0) * self._heading_b
        bb = b2 * b2
        b2 = b2 / np.sqrt((bb[0] + bb[1]) + bb[2])
        b1 = b2.take(_NEXT, 0) * b3.take(_AFTER, 0) - b2.take(_AFTER, 0) * b3.take(_NEXT, 0)

        q = state[3:7]
        rp = (q.take(_R_LEFT, 0) * q.take(_R_RIGHT % 4, 0)) * _R_SIGN
        rot = np.concatenate((2.0 * (rp[0:6] + rp[6:12]), 1.0 - 2.0 * (rp[12:15] + rp[15:18])))
        dots = (
            np.concatenate((f, b1, b2, b3)).take(_DOT_LEFT, 0) * rot.take(_DOT_RIGHT, 0)
        ).reshape(7, 3, -1)
        dots = (dots[:, 0] + dots[:, 1]) + dots[:, 2]
        thrust = dots[0]
        er = 0.5 * (dots[1:7:2] - dots[2:7:2])
        w = state[7:10]
        moment = (self._neg_kr * er - self._kw * w) + (self._gyro * w.take(_NEXT, 0)) * w.take(
            _AFTER, 0
        )
        commands, base = self.mix(thrust, moment)
        return commands, integral, 4.0 * base

    def mix(self, thrust: np.ndarray, moment: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Motor speeds (4, N), per-motor base thrust (N,)), desaturated as ``mix``."""
        vp = self.vehicle
        t_lo, t_hi = vp.thrust_min, vp.thrust_max
        r = moment / self._mix_scale
        rp = _ROLL_PITCH_X * r[0] + _ROLL_PITCH_Y * r[1]
        yw = _YAW * r[2]
        band = t_hi - t_lo
        spread = rp.max(axis=0) - rp.min(axis=0)
        over = spread > band
        if over.any():
            rp = rp * np.divide(band, spread, out=np.ones_like(spread), where=over)
        base = np.minimum(np.maximum(thrust / 4.0, t_lo - rp.min(axis=0)), t_hi - rp.max(axis=0))
        t = base + rp
        ty = t + yw
        up = yw > 0.0
        capped = (up & (ty > t_hi)) | ((yw < 0.0) & (ty < t_lo))
        share = np.ones_like(t)
        if capped.any():
            np.divide(np.where(up, t_hi - t, t_lo - t), yw, out=share, where=capped)
        s = np.maximum(share.min(axis=0), 0.0)
        inv_k = 1.0 / vp.thrust_coefficient
        return np.sqrt(np.maximum(t + s * yw, t_lo) * inv_k), base
