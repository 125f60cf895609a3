"""Floats as the text ``repr`` (and so ``json.dumps``) writes, many at once.

Python's ``repr`` of a float is the shortest decimal that reads back as the same float, the
nearest to it when several are as short (David Gay's dtoa): ~0.5 us a float, most of what a
recording's per-loop messages cost (a 100-UAV loop writes ~1,100 floats). orjson writes the
shortest nearest digits too, ~20 ns a float for a whole array in one call, and in the same
layout as ``repr`` for every magnitude in [``LOW``, ``HIGH``) and for zero (``12.5``,
``0.001``, ``-0.0``, ``100000.0``); outside it the two differ (``1e-05`` against
``0.00001``), so those values, and the non-finite ones (orjson writes ``null``), take
``repr``. The text is the same either way (``tests/unit/test_record_float_text.py`` holds
it equal to ``repr`` on millions of floats and on every pattern of bits near the range's
ends); without orjson, or when a probe at import disagrees, every float takes ``repr``.
"""

from __future__ import annotations

from typing import Any, Final

import numpy as np

LOW: Final = 1e-3
HIGH: Final = 1e15
"""orjson's text is ``repr``'s for ``LOW <= |x| < HIGH`` (and zero): both write such floats
without an exponent (``repr`` from 1e-4 to 1e16, orjson over a wider span)."""

_PROBES: Final = (
    0.0, -0.0, 1.0, -2.5, 0.1, 0.30000000000000004, 100000.0, 123456789012345.6,
    999999999999999.9, 0.001, 0.0012345678901234567, 1.7976931348623157, 5e-3, 2.0**-9,
    4503599627370496.0 / 8.0, 0.1 + 0.7, 80.00000000000001, -1e14,
)  # fmt: skip
"""Floats checked at import: orjson is used only if it writes each as ``repr`` does."""


def _fast_dumps() -> Any:
    """orjson's ``dumps`` of a float64 array when present and in agreement with ``repr`` on
    ``_PROBES``; else None."""
    try:
        import orjson
    except ImportError:
        return None
    option = orjson.OPT_SERIALIZE_NUMPY

    def dumps(flat: np.ndarray) -> bytes:
        return orjson.dumps(flat, option=option)

    try:
        probe = np.array(_PROBES, np.float64)
        agrees = dumps(probe)[1:-1].decode().split(",") == [repr(x) for x in _PROBES]
    except Exception:  # an orjson that cannot write arrays: the plain path
        return None
    return dumps if agrees else None


_DUMPS: Final = _fast_dumps()


def reprs(values: np.ndarray) -> list[str]:
    """``repr`` of every value of ``values`` (float64, any shape, C order)."""
    flat = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    if _DUMPS is None or not len(flat):
        return list(map(repr, flat.tolist()))
    texts = _DUMPS(flat)[1:-1].decode().split(",")
    size = np.abs(flat)
    # NaN fails both comparisons: it goes to repr with the other outliers.
    other = np.flatnonzero(~((size >= LOW) & (size < HIGH)) & (flat != 0.0))
    if len(other):
        for k, x in zip(other.tolist(), flat[other].tolist(), strict=True):
            texts[k] = repr(x)
    return texts


def fast() -> bool:
    """Whether ``reprs`` writes through orjson here."""
    return _DUMPS is not None
