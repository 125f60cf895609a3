"""``math.dist`` and ``math.hypot`` over arrays, to the bit: CPython 3.11's ``vector_norm``.

Pure (no I/O). ``np.sqrt(dx*dx + dy*dy + dz*dz)`` differs from ``math.dist`` in the last bit
now and then (one value in five); the batch engine compares goal distances against thresholds
exactly where ``SwarmAgent`` compares ``math.dist`` values, so it computes them the same way:
scale by the largest difference's power of two, square losslessly (Dekker), sum with the
error terms, take the root and one differential correction. ``tests/unit/test_exact.py``
checks it against ``math.dist`` on random and edge-case points.
"""

from __future__ import annotations

import math

import numpy as np

from swarmnet.core.types import Vec3

_SPLIT = 134217729.0
"""Veltkamp's constant, 2**27 + 1."""


def _mul(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Dekker's exact product: hi + lo == x * y."""
    t = x * _SPLIT
    xh = t - (t - x)
    xl = x - xh
    t = y * _SPLIT
    yh = t - (t - y)
    yl = y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


def norm3(d: np.ndarray) -> np.ndarray:
    """(M,) ``math.hypot(*row)`` of every row of (M, 3) ``d``."""
    a = np.abs(d)
    big = a.max(axis=1) if len(a) else np.zeros(0)
    out = big.copy()  # 0 is returned as it is
    found_nan = np.isnan(a).any(axis=1)
    out[found_nan] = math.nan
    out[np.isinf(a).any(axis=1)] = math.inf  # an infinity wins over a NaN, as in CPython
    _m, e = np.frexp(big)
    ok = ~found_nan & np.isfinite(big) & (big > 0.0) & (e >= -1022)
    if not ok.any():
        return out
    scale = np.ldexp(1.0, -e[ok])
    csum = np.ones(int(ok.sum()))
    frac1 = np.zeros_like(csum)
    frac2 = np.zeros_like(csum)
    for i in range(3):
        x = a[ok, i] * scale
        hi, lo = _mul(x, x)
        s = csum + hi  # fast two-sum: csum >= hi
        frac2 = frac2 + (hi - (s - csum))
        csum = s
        frac1 = frac1 + lo
    h = np.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _mul(-h, h)
    s = csum + hi
    frac2 = frac2 + (hi - (s - csum))
    csum = s
    frac1 = frac1 + lo
    x = csum - 1.0 + (frac1 + frac2)
    h = h + x / (2.0 * h)
    out[ok] = h / scale
    tiny = ~found_nan & (big > 0.0) & (e < -1022)
    for row in np.flatnonzero(tiny).tolist():  # subnormal differences: not worth vectorizing
        out[row] = math.hypot(*d[row].tolist())
    return out


def dist_to(points: np.ndarray, q: Vec3) -> np.ndarray:
    """(M,) ``math.dist(point, q)`` of every row of (M, 3) ``points``."""
    return norm3(points - np.asarray(q, np.float64))
