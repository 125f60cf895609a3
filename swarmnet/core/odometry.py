"""A UAV's own odometry: truth plus seeded Gauss–Markov position drift and white velocity noise.

The drift is first-order Gauss–Markov per axis (stationary standard deviation ``sigma``,
correlation time ``tau``), the usual model of GPS-like slowly wandering position error.
Random draws come from a stream keyed by (scenario seed, UAV id) alone, so a UAV's noise does
not depend on how many other UAVs exist or in which order they are stepped.
"""

from __future__ import annotations

import math
import random

from swarmnet.core.params import OdometryParams
from swarmnet.core.types import Odometry, Vec3

# Stream tags keep independent random streams of one UAV apart (odometry, spawn, wind ...).
STREAM_ODOMETRY = 1


def stream_seed(seed: int, uav_id: int, stream: int) -> int:
    """A deterministic integer seed for one (scenario seed, UAV, purpose) stream.

    Python's ``hash`` is salted per process, so we mix with fixed odd constants instead.
    """
    return (seed * 0x9E3779B1 + uav_id * 0x85EBCA77 + stream * 0xC2B2AE3D) & 0xFFFFFFFFFFFF


class OdometrySensor:
    """Produces the UAV's noisy odometry once per loop, advancing the drift by ``dt``."""

    def __init__(self, uav_id: int, params: OdometryParams, seed: int, dt: float) -> None:
        self.uav_id = uav_id
        self._params = params
        self._rng = random.Random(stream_seed(seed, uav_id, STREAM_ODOMETRY))
        self._decay = math.exp(-dt / params.correlation_time_s)
        self._kick = params.position_sigma_m * math.sqrt(1.0 - self._decay * self._decay)
        g = self._rng.gauss
        s = params.position_sigma_m
        # Start in the stationary distribution so the noise level does not ramp up.
        self.bias: Vec3 = (g(0.0, s), g(0.0, s), g(0.0, s))
        self._seq = 0

    def measure(self, t: float, position: Vec3, velocity: Vec3) -> Odometry:
        """Odometry at time ``t`` of a UAV truly at ``position`` moving at ``velocity`` (m/s)."""
        g = self._rng.gauss
        a, k, sv = self._decay, self._kick, self._params.velocity_sigma_mps
        b = self.bias
        self.bias = (
            a * b[0] + k * g(0.0, 1.0),
            a * b[1] + k * g(0.0, 1.0),
            a * b[2] + k * g(0.0, 1.0),
        )
        b = self.bias
        odom = Odometry(
            uav_id=self.uav_id,
            seq=self._seq,
            stamp=t,
            position=(position[0] + b[0], position[1] + b[1], position[2] + b[2]),
            velocity=(velocity[0] + g(0.0, sv), velocity[1] + g(0.0, sv), velocity[2] + g(0.0, sv)),
        )
        self._seq += 1
        return odom
