"""Value types shared by the pure core: vectors, odometry, obstacles.

Vectors are plain ``tuple[float, float, float]`` on purpose: the hot loops (forces, physics)
run on plain floats, which on 3-vectors is ~10x faster than numpy here (DESIGN §3, §5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]

ZERO3: Vec3 = (0.0, 0.0, 0.0)


def add(a: Vec3, b: Vec3) -> Vec3:
    """a + b, component-wise."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub(a: Vec3, b: Vec3) -> Vec3:
    """a - b, component-wise."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def scale(a: Vec3, k: float) -> Vec3:
    """``a`` times the scalar ``k``."""
    return (a[0] * k, a[1] * k, a[2] * k)


def dot(a: Vec3, b: Vec3) -> float:
    """The dot product a . b."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a: Vec3) -> float:
    """The Euclidean length of ``a``."""
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def limit(a: Vec3, max_norm: float) -> Vec3:
    """``a`` scaled down to ``max_norm`` if longer; unchanged otherwise."""
    n = norm(a)
    if n <= max_norm or n == 0.0:
        return a
    return scale(a, max_norm / n)


@dataclass(frozen=True, slots=True)
class Odometry:
    """What a UAV broadcasts about itself: its own (noisy) estimate of its state.

    ``stamp`` is simulated time in seconds; ``velocity`` is in m/s.
    """

    uav_id: int
    seq: int
    stamp: float
    position: Vec3
    velocity: Vec3


@dataclass(frozen=True, slots=True)
class Cylinder:
    """A vertical cylinder (a tree): axis along z through ``(x, y)``, ``z_min`` to ``z_max``."""

    x: float
    y: float
    radius: float
    z_min: float = 0.0
    z_max: float = 30.0


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned box (a wall): ``center`` and full side lengths ``size``."""

    center: Vec3
    size: Vec3


Obstacle = Cylinder | Box
