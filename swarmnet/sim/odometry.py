"""Every UAV's odometry sensor at once, drawing from each UAV's own random stream.

``OdometrySensor`` (swarmnet.core.odometry) draws six Gaussians a loop from a
``random.Random`` per UAV: three for the drift, three for the velocity noise. Here each UAV's
stream is drawn ahead in blocks of ``BLOCK`` loops, in the same order, and the drift and the
noise are applied to all UAVs as arrays with the same floating-point operations, so every
value is the sensor's to the bit.

A block is drawn without calling ``random.gauss`` 6000 times a loop at 1000 UAVs: after the
sensor's start-up draws, each UAV's own ``random.Random`` hands over the block's 32-bit words
at once (``randbytes``: ``getrandbits``'s words, first drawn first), from which numpy makes
the very doubles ``random.random`` makes of them (its 53-bit formula ``(a >> 5, b >> 6)``,
every step exact), and ``gauss``'s Box-Muller is computed for all of the block at once:
``*``, ``-`` and ``sqrt`` in numpy (correctly rounded, as Python's), ``log``, ``cos`` and
``sin`` by the ``math`` functions ``random`` calls (numpy's may round differently). Each
UAV's second value of a pair is kept for its next draw, as ``gauss`` keeps ``gauss_next``.
At start-up the twin is checked against ``random.gauss`` itself on a probe stream; if they
ever differed (another Python's ``random``) the blocks come from ``random.gauss`` as before.

A draw is kept as ``rng.gauss(0.0, 1.0)`` = ``0.0 + z * 1.0`` (``-0.0`` becomes ``0.0``,
which ``0.0 + z * sigma`` turns into the same ``0.0`` the sensor gets).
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
_DRAWS = 6 * BLOCK
_TWOPI = 2.0 * math.pi  # random.TWOPI


_RES53_SHIFTS = np.array([5, 6], np.uint32)
"""``random.random``'s two words a double: ``a >> 5`` (27 bits) and ``b >> 6`` (26 bits)."""


def _random_doubles(rng: random.Random, count: int) -> np.ndarray:
    """The next ``count`` values of ``rng.random()``, bit for bit, drawn at once.

    ``random.random`` is ``(a * 67108864.0 + b) / 2**53`` of two words; ``randbytes`` is
    ``getrandbits``, whose words come first drawn first (little-endian; the start-up probe
    ``_twin_holds`` catches a Python where it is not so). Not numpy's ``RandomState``: its
    import (``numpy.random``) was ~10 ms of every ``swarm sim``'s start-up."""
    words = np.frombuffer(rng.randbytes(8 * count), dtype="<u4").reshape(count, 2)
    a, b = (words >> _RES53_SHIFTS).T
    return (a * 67108864.0 + b) * (1.0 / 9007199254740992.0)


def _gauss_block(streams: Sequence[random.Random], carry: np.ndarray, pairs: int) -> np.ndarray:
    """(N, 1 + 2 * pairs) the next Gaussians of each stream: its kept ``gauss_next``
    (``carry``) and then ``pairs`` Box-Muller pairs, as ``random.gauss`` yields them."""
    n = len(streams)
    u = np.empty((n, 2 * pairs))
    for i, stream in enumerate(streams):
        u[i] = _random_doubles(stream, 2 * pairs)
    x2pi = u[:, 0::2] * _TWOPI
    log = np.fromiter(map(math.log, (1.0 - u[:, 1::2]).ravel().tolist()), float, n * pairs)
    g2rad = np.sqrt(-2.0 * log.reshape(n, pairs))
    angles = x2pi.ravel().tolist()
    out = np.empty((n, 1 + 2 * pairs))
    out[:, 0] = carry
    out[:, 1::2] = np.fromiter(map(math.cos, angles), float, n * pairs).reshape(n, pairs) * g2rad
    out[:, 2::2] = np.fromiter(map(math.sin, angles), float, n * pairs).reshape(n, pairs) * g2rad
    return out


def _twin_holds() -> bool:
    """Whether ``_gauss_block`` repeats ``random.gauss`` on a probe stream, bit for bit."""
    probe = random.Random(20261216)
    want = [probe.gauss(0.0, 1.0) for _ in range(42)]
    twin = random.Random(20261216)
    first = twin.gauss(0.0, 1.0)
    carry = twin.getstate()[2]
    got = [first, *_gauss_block([twin], np.array([carry]), 20)[0].tolist()]
    return [0.0 + z * 1.0 for z in got] == want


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
        # Three start-up draws leave every stream with a kept second value of a pair.
        carried = [r.getstate()[2] for r in self._rngs]
        self._streams: list[random.Random] | None = None
        if self._rngs and all(c is not None for c in carried) and _twin_holds():
            self._carry = np.array(carried, np.float64)
            self._streams = self._rngs

    def _refill(self) -> None:
        n = len(self._rngs)
        if self._streams is not None:
            # 1 kept + 2 * (DRAWS / 2) = DRAWS + 1 values: the last is kept for next time.
            values = _gauss_block(self._streams, self._carry, _DRAWS // 2)
            self._carry = values[:, _DRAWS].copy()
            draws = 0.0 + values[:, :_DRAWS] * 1.0
        else:
            draws = np.array(
                [[r.gauss(0.0, 1.0) for _ in range(_DRAWS)] for r in self._rngs], np.float64
            )
        self._block = draws.reshape(n, BLOCK, 6).transpose(1, 0, 2).copy()
        self._next = 0

    def measure(self, position: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) odometry position and velocity of UAVs truly at ``position``, ``velocity``."""
        if self._next == len(self._block):
            self._refill()
        z = self._block[self._next]
        self._next += 1
        self.bias = self._decay * self.bias + self._kick * z[:, :3]
        return position + self.bias, velocity + (0.0 + z[:, 3:] * self._sv)
