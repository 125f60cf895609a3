"""Numbers as JSON text, many at once (what most of a large recording's cost is)."""

from __future__ import annotations

from typing import Final

import numpy as np

_COMMA: Final = ord(",")
_ZERO: Final = ord("0")


def int_text(values: np.ndarray) -> tuple[bytes, np.ndarray]:
    """The decimal text of non-negative ``values``, each followed by a comma, in one buffer;
    and ``starts`` (len + 1): value k's text begins at ``starts[k]``. Written digit by digit
    for all values at once: ~3x cheaper than json's encoder for the 10^5 ids of a 1000-UAV
    loop. The list of values k..l-1 is ``text[starts[k]:starts[l] - 1]``."""
    v = np.asarray(values, np.int64)
    digits = np.ones(len(v), np.int64)
    power, top = 10, int(v.max(initial=0))
    while power <= top:
        digits += v >= power
        power *= 10
    starts = np.zeros(len(v) + 1, np.int64)
    np.cumsum(digits + 1, out=starts[1:])
    text = np.full(int(starts[-1]), _COMMA, np.uint8)
    rest, at = v.copy(), starts[:-1] + digits - 1  # each value's last digit
    for place in range(int(digits.max(initial=0))):
        has = digits > place
        text[at[has]] = _ZERO + rest[has] % 10
        rest //= 10
        at -= 1
    return text.tobytes(), starts
