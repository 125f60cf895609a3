"""Numbers as JSON text, many at once (what most of a large recording's cost is)."""

from __future__ import annotations

from functools import lru_cache
from typing import Final

import numpy as np

from swarmnet.record import text_compiled

_COMMA: Final = ord(",")
_ZERO: Final = ord("0")
TABLE_DIGITS: Final = 5
"""Values below 10^5 (every UAV id, 0..9999, and every index of a radio-graph line list up to
10^5 UAVs) are written from a table of their texts: one gather and one compress of bytes,
~2x cheaper than digit by digit (the table is 10^5 x 6 bytes, made once)."""


@lru_cache(maxsize=TABLE_DIGITS)
def _table(digits: int) -> tuple[np.ndarray, np.ndarray]:
    """(10^digits, digits + 1) uint8: row v is v's decimal text and a comma, zero-padded;
    and each row's text length (with the comma)."""
    top = 10**digits
    text, starts = _digit_text(np.arange(top, dtype=np.int64))
    lengths = np.diff(starts)
    rows = np.zeros((top, digits + 1), np.uint8)
    flat = np.frombuffer(text, np.uint8)
    column = np.arange(len(flat)) - np.repeat(starts[:-1], lengths)
    rows[np.repeat(np.arange(top), lengths), column] = flat
    return rows, lengths


@lru_cache(maxsize=TABLE_DIGITS)
def _words(digits: int) -> np.ndarray:
    """``_table(digits)``'s rows zero-padded to 4 or 8 bytes, one uint32 / uint64 each: a
    gather of whole words is ~2x cheaper than one of (n, digits + 1) byte rows."""
    rows, _ = _table(digits)
    width = 4 if rows.shape[1] <= 4 else 8
    padded = np.zeros((len(rows), width), np.uint8)
    padded[:, : rows.shape[1]] = rows
    return padded.view(np.uint32 if width == 4 else np.uint64).ravel()


def int_text(values: np.ndarray, *, starts: bool = True) -> tuple[bytes, np.ndarray]:
    """The decimal text of non-negative ``values``, each followed by a comma, in one buffer;
    and ``starts`` (len + 1): value k's text begins at ``starts[k]``. ~3-6x cheaper than json's
    encoder for the 10^5 ids of a 1000-UAV loop. The list of values k..l-1 is
    ``text[starts[k]:starts[l] - 1]``. ``starts=False``: only the text (``starts`` empty)."""
    v = np.asarray(values, np.int64)
    top = int(v.max(initial=0))
    if top >= 10**TABLE_DIGITS:
        return _digit_text(v)
    digits = max(1, len(str(top)))
    rows, lengths = _table(digits)
    if len(v) >= text_compiled.MIN_COMPILED:
        twin = text_compiled.kernel("table_text")
        if twin is not None:  # a large run that loaded numba: one pass, the same bytes
            text, at = twin(v, rows, lengths, starts)
            return text.tobytes(), at
    at = np.zeros(len(v) + 1 if starts else 0, np.int64)
    if starts:
        np.cumsum(lengths[v], out=at[1:])
    flat = _words(digits)[v].view(np.uint8)
    return flat[flat != 0].tobytes(), at


def _digit_text(v: np.ndarray) -> tuple[bytes, np.ndarray]:
    """``int_text`` written digit by digit for all values at once (any size)."""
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
