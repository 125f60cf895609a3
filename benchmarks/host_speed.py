"""How fast the host itself is, minute to minute: a fixed piece of work timed beside benchmarks.

This machine runs the same work ~1.5x apart from one minute to the next (the host under the VM
has two speeds; docs/benchmarks.md, issue 13), more than most changes measured. So every
benchmark that times runs puts the host's speed beside its rows: :func:`calibrate`'s CPU µs
(the interpreter work a UAV loop is made of), best of 7 just before each timed run, and the
row shows their median (:class:`HostSpeed`). A slow row with a high "host µs" was a slow host,
not a slower tree.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

HOST_NOTE = (
    "The host's speed beside each row: `host_speed.calibrate`'s fixed Python work, CPU µs, "
    "best of 7 just before each {what}, median (this machine runs it in ~2,500 µs in its fast "
    "phases and ~3,700 in its slow ones, minutes apart)."
)
"""The line a benchmark prints above a table with a "host µs" column; ``{what}`` is what each
sample was taken before ("process", "run")."""


def _calibration_work() -> float:
    """A fixed piece of interpreter work: float arithmetic, tuples, small dicts and lists, the
    operations a UAV loop is made of (~3 ms on this machine)."""
    total = 0.0
    table: dict[int, tuple[float, float, float]] = {}
    for i in range(20_000):
        p = (i * 0.5, i * 0.25, 1.0)
        table[i & 63] = p
        total += p[0] * p[1] - p[2]
    rows = [v for v in table.values() if v[0] > 1.0]
    return total + len(rows)


_SWEEP = np.zeros(32 << 20, np.uint8)
"""32 MB, more than the caches: one byte a cache line read is memory's speed."""


def calibrate(repeats: int = 7) -> tuple[float, float, float]:
    """The best of ``repeats`` timings of ``_calibration_work`` (CPU µs, wall µs) and of a
    read of one byte a cache line of 32 MB (wall µs). Best of a few, so that a preemption
    inside one timing does not count; what is left is the speed of the core and of the memory
    this process got (a slow or contended host shows here, the run's own load not)."""
    cpu, wall, memory = [], [], []
    for _ in range(repeats):
        c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        _calibration_work()
        cpu.append(time.thread_time_ns() - c0)
        wall.append(time.perf_counter_ns() - w0)
        m0 = time.perf_counter_ns()
        int(_SWEEP[::64].sum())
        memory.append(time.perf_counter_ns() - m0)
    return min(cpu) / 1e3, min(wall) / 1e3, min(memory) / 1e3


class HostSpeed:
    """The host's speed over one row of a table: :func:`calibrate`'s CPU µs, taken by
    :meth:`before_run` just before each timed run of the row, shown as their median."""

    def __init__(self) -> None:
        self.samples: list[float] = []

    def before_run(self) -> None:
        """Time the fixed work now (~25 ms), just before a timed run."""
        self.samples.append(calibrate()[0])

    def cell(self) -> str:
        """The table cell: the median of the samples, or "-" when none were taken."""
        return f"{statistics.median(self.samples):,.0f}" if self.samples else "-"
