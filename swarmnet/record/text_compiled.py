"""Compiled twins of the recorder's costliest array passes, for runs that loaded numba.

:func:`split_links` is ``link_keys.split`` (its bitmap case), :func:`directed_keys`
``link_keys.directed`` (dense ranks), :func:`contains_dense` ``link_keys.contains`` (bitmap
case) and :func:`table_text` ``numbers.int_text`` (its table case), written as plain loops:
one pass over the keys or the ids instead of numpy's several (shifts, masks, scatter,
gather, compress, each a temporary).
The simulator compiles them as one family through ``swarmnet.sim.compiled`` (no fastmath;
integers only, so nothing rounds) and hands them over (:func:`install`) only in a run that
loaded numba for its own kernels (a large ``swarm sim``; the recorder, a layer below, imports
neither): a recording never pays numba's loading itself, and a UAV process, ``swarm record``
or a small run keeps the numpy path, which stays the reference
(``tests/unit/test_record_compiled.py`` holds the two equal byte for byte) and the fallback
with ``SWARMNET_JIT=0``. Arrays shorter than :data:`MIN_COMPILED` keep numpy too: a 9-UAV
multirotor run (numba loaded) never runs these for a few dozen ids.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, Final

import numpy as np

SHIFT: Final = 32
LOW_BITS: Final = (1 << 31) - 1
"""``link_keys.SHIFT`` and ``MAX_ID`` (a key's two ids), repeated: this module imports nothing
of the recorder's, so its source alone keys the compiled cache."""

MIN_COMPILED: Final = 4096
"""Arrays shorter than this keep the numpy path (a 100-UAV loop's ids are ~1,000)."""


def split_links(keys: np.ndarray, m: int) -> tuple[np.ndarray, np.ndarray]:
    """``link_keys.split(keys, m)`` for ``m * m <= DENSE_PAIRS``: (mutual, one-way) unordered
    keys, each sorted, of sorted unique directed ``keys`` of ranks < ``m``."""
    n = len(keys)
    bitmap = np.zeros(m * m, np.bool_)
    for k in range(n):
        bitmap[(keys[k] >> SHIFT) * m + (keys[k] & LOW_BITS)] = True
    mutual = np.empty(n, np.int64)
    one_way = np.empty(n, np.int64)
    n_mutual = 0
    n_one_way = 0
    for k in range(n):
        a = keys[k] >> SHIFT
        b = keys[k] & LOW_BITS
        if bitmap[b * m + a]:
            if a < b:  # a mutual link once, from its smaller end (keys sorted: mutual is)
                mutual[n_mutual] = keys[k]
                n_mutual += 1
        else:
            lo, hi = (a, b) if a < b else (b, a)
            one_way[n_one_way] = (lo << SHIFT) | hi
            n_one_way += 1
    return mutual[:n_mutual].copy(), np.sort(one_way[:n_one_way])


def table_text(
    values: np.ndarray, rows: np.ndarray, lengths: np.ndarray, starts: bool
) -> tuple[np.ndarray, np.ndarray]:
    """``numbers.int_text``'s table case: the uint8 text of ``values`` (each its row of
    ``rows``, ``lengths[v]`` bytes with the comma) and, with ``starts``, where each begins."""
    n = len(values)
    width = rows.shape[1]
    total = 0
    for k in range(n):
        total += lengths[values[k]]
    # Every row written whole (a fixed-length copy the compiler unrolls), the next one over
    # its zero padding: ``width`` bytes of slack at the end, cut off.
    text = np.empty(total + width, np.uint8)
    at = np.zeros(n + 1 if starts else 0, np.int64)
    end = 0
    for k in range(n):
        v = values[k]
        for j in range(width):
            text[end + j] = rows[v, j]
        end += lengths[v]
        if starts:
            at[k + 1] = end
    return text[:total], at


def directed_keys(
    owners: np.ndarray, bounds: np.ndarray, ids: np.ndarray, table: np.ndarray
) -> np.ndarray:
    """``link_keys.directed`` through a dense rank ``table`` (``Ranks.table``): sorted unique
    keys ``rank(i) << 32 | rank(j)`` of i holding j, both known, i != j."""
    keys = np.empty(len(ids), np.int64)
    n = 0
    ascending = True
    last = -1
    for k in range(len(owners)):
        src = table[owners[k]]
        if src < 0:
            continue
        for e in range(bounds[k], bounds[k + 1]):
            dst = table[ids[e]]
            if dst < 0 or dst == src:
                continue
            key = (src << SHIFT) | dst
            if key <= last:
                ascending = False
            last = key
            keys[n] = key
            n += 1
    if ascending:  # a table's entries by owner, then id: the usual loop, no sort
        return keys[:n].copy()
    ordered = np.sort(keys[:n])
    kept = 0
    for k in range(n):
        if k == 0 or ordered[k] != ordered[k - 1]:
            ordered[kept] = ordered[k]
            kept += 1
    return ordered[:kept].copy()


def contains_dense(keys: np.ndarray, values: np.ndarray, m: int) -> np.ndarray:
    """``link_keys.contains`` for ``m * m <= DENSE_PAIRS``: which ``values`` are in ``keys``."""
    bitmap = np.zeros(m * m, np.bool_)
    for k in range(len(keys)):
        bitmap[(keys[k] >> SHIFT) * m + (keys[k] & LOW_BITS)] = True
    found = np.empty(len(values), np.bool_)
    for k in range(len(values)):
        found[k] = bitmap[(values[k] >> SHIFT) * m + (values[k] & LOW_BITS)]
    return found


FAMILY: Final = (split_links, table_text, directed_keys, contains_dense)
_KERNELS: dict[str, Callable[..., Any]] = {}


def install(twins: Mapping[str, Callable[..., Any]]) -> None:
    """Take ``twins`` (this family compiled, by name) for the rest of the process: the
    simulator calls it (``swarmnet.sim.record_compiled``) in a run that loaded numba."""
    _KERNELS.update({name: twins[name] for name in (f.__name__ for f in FAMILY)})


def uninstall() -> None:
    """Back to the numpy path (tests)."""
    _KERNELS.clear()


def kernel(name: str) -> Callable[..., Any] | None:
    """The compiled twin ``name``, or None (not installed: the numpy path)."""
    return _KERNELS.get(name)
