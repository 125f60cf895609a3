"""Every float text of one loop's messages, written in one call (``float_text.reprs``).

A loop's ``/swarm/states``, poses and radio graph hold the UAVs' positions, velocities,
odometry positions and headings: ``loop_floats`` writes all of them at once (one orjson call
instead of three, ~10 us each at 9 UAVs) and hands each message its columns.
"""

from __future__ import annotations

from itertools import chain
from typing import NamedTuple

import numpy as np

from swarmnet.record.float_text import reprs
from swarmnet.record.loop_text import POINT_FMT, SEP, headings, repeated


class LoopFloats(NamedTuple):
    """The float texts of one loop (every value finite)."""

    point: list[str]
    """Row k's true position as a JSON point (``POINT_FMT``)."""
    rest: list[list[str]]
    """The texts of ``values``' columns 3 to 8 (velocity, odometry position), one list each."""
    heading: tuple[list[str], list[str]] | None
    """The texts of ``headings``' (z, w) per row, or None when not asked."""


def loop_floats(values: np.ndarray, with_headings: bool) -> LoopFloats:
    """The texts of (N, 9) ``values`` (finite: position, velocity, odometry position per
    row), and with ``with_headings`` of every row's heading along its velocity."""
    n = len(values)
    block = np.empty((11 if with_headings else 9, n), np.float64)
    block[:9] = values.T
    if with_headings:
        qz, qw = headings(values[:, 3:5])
        block[9], block[10] = qz, qw
    texts = reprs(block)  # column after column
    column = [texts[c * n : (c + 1) * n] for c in range(len(block))]
    if n:
        xyz = chain.from_iterable(zip(column[0], column[1], column[2], strict=True))
        point = (repeated(POINT_FMT, n, SEP) % tuple(xyz)).split(SEP)
    else:
        point = []
    heading = (column[9], column[10]) if with_headings else None
    return LoopFloats(point, column[3:9], heading)
