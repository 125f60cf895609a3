"""Every UAV's odometry sensor at once, drawing from each UAV's own random stream.

``OdometrySensor`` (swarmnet.core.odometry) draws six Gaussians a loop from a
``random.Random`` per UAV: three for the drift, three for the velocity noise. Here each UAV's
stream is drawn ahead in blocks of ``BLOCK`` loops, in the same order, and the drift and the
noise are applied to all UAVs as arrays with the same floating-point operations, so every
value is the sensor's to the bit.

A draw is kept as ``rng.gauss(0.0, 1.0)`` = ``0.0 + z * 1.0`` = ``z`` (``-0.0`` becomes
``0.0``, which ``0.0 + z * sigma`` turns into the same ``0.0`` the sensor gets).
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence

import numpy as np

from swarmnet.core.odometry import STREAM_ODOMETRY, stream_seed
from swarmnet.core.params import OdometryParams

BLOCK = 50
"""Loops drawn ahead per refill (6 draws per UAV and loop)."""


class BatchOdometry:
    """The odometry of N UAVs (in ``uav_ids`` order), one ``measure`` per loop."""

    def __init__(
        self, uav_ids: Sequence[int], params: OdometryParams, seed: int, dt: float
    ) -> None:
        self._rngs = [random.Random(stream_seed(seed, uid, STREAM_ODOMETRY)) for uid in uav_ids]
        self._decay = math.exp(-dt / params.correlation_time_s)
        self._kick = params.position_sigma_m * math.sqrt(1.0 - self._decay * self._decay)
        self._sv = params.velocity_sigma_mps
        s = params.position_sigma_m
        # Start in the stationary distribution, as the sensor does.
        self.bias = np.array(
            [[r.gauss(0.0, s), r.gauss(0.0, s), r.gauss(0.0, s)] for r in self._rngs],
            np.float64,
        ).reshape(len(self._rngs), 3)
        """(N, 3) position error of the last measurement, m."""
        self._block = np.zeros((0, len(self._rngs), 6))
        self._next = 0

    def _refill(self) -> None:
        draws = []
        for rng in self._rngs:
            g = rng.gauss
            draws.append([g(0.0, 1.0) for _ in range(6 * BLOCK)])
        n = len(self._rngs)
        self._block = np.array(draws, np.float64).reshape(n, BLOCK, 6).transpose(1, 0, 2).copy()
        self._next = 0

    def measure(self, position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) odometry position and velocity of UAVs truly at ``position``, ``velocity``."""
        if self._next == len(self._block):
            self._refill()
        z = self._block[self._next]
        self._next += 1
        self.bias = self._decay * self.bias + self._kick * z[:, :3]
        return position + self.bias, velocity + (0.0 + z[:, 3:] * self._sv)
