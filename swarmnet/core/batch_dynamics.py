"""``Multirotor.step`` for N vehicles at once, over (rows, N) arrays, bit for bit.

Bit for bit: every element goes through the floating-point operations of the scalar step in
the same order (IEEE basic operations and ``sqrt`` round the same in numpy as in Python).
Where the scalar code subtracts, the batch adds a product with a negated factor
(``a - b*c == a + b*(-c)`` exactly), so the terms of all components can be formed by one
gather and one multiply; sums are written out term by term, never reduced by numpy (whose
summation order is not the scalar one). ``tests/property/test_batch_flight.py`` checks the
bytes against ``Multirotor.step`` for N = 1 and for a batch.

Layout: position ``(3, N)``; state ``(10, N)`` = velocity (3), quaternion w, x, y, z (4),
body rates (3); motor speeds ``(4, N)``; the wind each vehicle feels ``(3, N)``. The
operation count per step does not depend on N, which is where the speed comes from: nine
UAVs cost about what one costs.
"""

from __future__ import annotations

import math

import numpy as np

from swarmnet.core.dynamics import MultirotorParams, WindParams, step_constants

_QW, _QX, _QY, _QZ, _WX, _WY, _WZ = 3, 4, 5, 6, 7, 8, 9
_NEG = 10  # marks a negated factor: row + _NEG

# The products of one derivative, as (left, right) rows of x (right + _NEG: negated):
#   0-1: qx*qz, qy*qz; 2-3: qw*qy, qw*(-qx)   -> the thrust direction's x and y
#   4-5: qx*qx, qy*qy                          -> its z
#   6-17: the three terms of each quaternion rate component (see ``_deriv``)
_LEFT = np.array(
    [_QX, _QY, _QW, _QW, _QX, _QY,
     _QX, _QW, _QW, _QW,
     _QY, _QY, _QZ, _QX,
     _QZ, _QZ, _QX, _QY],
)  # fmt: skip
_RIGHT = np.array(
    [_QZ, _QZ, _QY, _QX + _NEG, _QX, _QY,
     _WX, _WX, _WY, _WZ,
     _WY, _WZ, _WX, _WY,
     _WZ, _WY + _NEG, _WZ + _NEG, _WX + _NEG],
)  # fmt: skip
# a * (-b) == (a * b) * -1 exactly: the negated factors become a sign per product.
_SIGN = np.where(_RIGHT >= _NEG, -1.0, 1.0).reshape(-1, 1)
_GYRO_LEFT = np.array([_WY, _WZ, _WX])
_GYRO_RIGHT = np.array([_WZ, _WX, _WY])
# Motor i's sign in (collective, roll, pitch, yaw): dynamics.Multirotor._wrench written as sums.
_MIX_SIGNS = np.array(
    [[1.0, -1.0, -1.0, -1.0], [1.0, 1.0, 1.0, -1.0], [1.0, 1.0, -1.0, 1.0], [1.0, -1.0, 1.0, 1.0]]
)


class BatchDynamics:
    """Steps N multirotors with equal parameters by ``dt`` (fixed, as the flight stack uses)."""

    def __init__(self, params: MultirotorParams, wind: WindParams, dt: float) -> None:
        self.params = params
        self.dt = dt
        self.lag_half, self.lag_full, self.gust_phi, self.gust_kick = step_constants(
            params, wind, dt
        )
        self.steady = np.array(wind.steady, np.float64).reshape(3, 1)
        arm = params.arm_length * math.sqrt(0.5)
        yaw = params.torque_coefficient / params.thrust_coefficient
        self._signs = [_MIX_SIGNS[i].reshape(1, 4, 1) for i in range(4)]
        self._wrench_scale = np.array([1.0, arm, arm, yaw]).reshape(1, 4, 1)
        inv_m = 1.0 / params.mass
        self._inv_m = inv_m
        cxy, cz = params.drag_xy * inv_m, params.drag_z * inv_m
        self._drag = np.array([[cxy], [cxy], [cz]])
        jx, jy, jz = params.inertia
        self._inertia = np.array([[jx], [jy], [jz]])
        self._gyro = np.array([[(jy - jz) / jx], [(jz - jx) / jy], [(jx - jy) / jz]])
        self._quat_scale = np.array([[-0.5], [0.5], [0.5], [0.5]])

    def wrenches(self, motors: np.ndarray) -> np.ndarray:
        """(3, 4, N) collective thrust and body torques for (3, 4, N) motor speeds."""
        t = (self.params.thrust_coefficient * motors) * motors
        s = self._signs
        total = ((t[:, 0:1] * s[0] + t[:, 1:2] * s[1]) + t[:, 2:3] * s[2]) + t[:, 3:4] * s[3]
        return total * self._wrench_scale

    def _deriv(self, x: np.ndarray, wrench: np.ndarray, wind: np.ndarray) -> np.ndarray:
        """(10, N) time derivative of velocity, quaternion and body rates."""
        out = np.empty_like(x)
        p = (x.take(_LEFT, 0) * x.take(_RIGHT % _NEG, 0)) * _SIGN
        f = wrench[0] * self._inv_m
        r = x[0:3] - wind
        rr = r * r
        speed = np.sqrt((rr[0] + rr[1]) + rr[2])
        drag = (self._drag * speed) * r
        np.subtract((f * 2.0) * (p[0:2] + p[2:4]), drag[0:2], out=out[0:2])
        out[2] = ((f * (1.0 - 2.0 * (p[4] + p[5]))) - drag[2]) - self.params.gravity
        np.multiply(self._quat_scale, (p[6:10] + p[10:14]) + p[14:18], out=out[3:7])
        gyro = (self._gyro * x.take(_GYRO_LEFT, 0)) * x.take(_GYRO_RIGHT, 0)
        np.add(wrench[1:4] / self._inertia, gyro, out=out[7:10])
        return out

    def step(
        self, position: np.ndarray, x: np.ndarray, motors: np.ndarray, commands: np.ndarray,
        wind: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
        """(position, state, motors) after one RK4 step with (4, N) motor speed commands."""
        p = self.params
        c = np.minimum(np.maximum(commands, p.motor_speed_min), p.motor_speed_max)
        lag = motors - c
        m_end = c + lag * self.lag_full
        wr = self.wrenches(np.stack((motors, c + lag * self.lag_half, m_end)))
        dt = self.dt
        h2, h6 = 0.5 * dt, dt / 6.0
        k1 = self._deriv(x, wr[0], wind)
        k2 = self._deriv(x + h2 * k1, wr[1], wind)
        k3 = self._deriv(x + h2 * k2, wr[1], wind)
        k4 = self._deriv(x + dt * k3, wr[2], wind)
        new_position = position + (dt * x[0:3] + (h6 * dt) * ((k1[0:3] + k2[0:3]) + k3[0:3]))
        new = x + h6 * ((k1 + 2.0 * (k2 + k3)) + k4)
        q = new[3:7]
        qq = q * q
        new[3:7] = q * (1.0 / np.sqrt(((qq[0] + qq[1]) + qq[2]) + qq[3]))
        return new_position, new, m_end
