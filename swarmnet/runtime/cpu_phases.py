"""Measurement: a realtime UAV process's own CPU per loop, by phase, in the real run.

Off unless ``SWARMNET_CPU_PHASES`` names a folder (``benchmarks/bench_uav_cpu.py --real`` sets
it): then the loop marks the end of every phase and this counts the CPU time of the loop's
thread (``time.thread_time_ns``, user + system, so a wake-up's kernel work is in it) since the
previous mark, from loop ``WARM_LOOPS`` on, and the process writes ``<folder>/uav<K>.json`` at
exit. Off, a mark is one
attribute test.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

ENV = "SWARMNET_CPU_PHASES"
WARM_LOOPS = 50


class CpuPhases:
    """CPU ns of this thread per phase, between consecutive ``mark`` calls."""

    def __init__(self, folder: str | None = None) -> None:
        self.folder = Path(folder) if folder else None
        self.ns: dict[str, int] = {}
        self.loops = 0
        self.batches = 0
        """Radio batches taken in."""
        self._last = time.thread_time_ns()
        self._warm = False

    @classmethod
    def from_env(cls) -> CpuPhases:
        """Counting if ``SWARMNET_CPU_PHASES`` is set, else off."""
        return cls(os.environ.get(ENV))

    def mark(self, phase: str) -> None:
        """The CPU since the previous mark was spent in ``phase``."""
        if self.folder is None:
            return
        now = time.thread_time_ns()
        self.ns[phase] = self.ns.get(phase, 0) + now - self._last
        self._last = now

    def loop_done(self) -> None:
        """One loop more; the first ``WARM_LOOPS`` are forgotten (start-up, first calls)."""
        self.loops += 1
        if self.loops == WARM_LOOPS and not self._warm:
            self._warm = True
            self.ns.clear()
            self.loops = self.batches = 0

    def write(self, uav_id: int) -> None:
        """``<folder>/uav<K>.json``: loops and ns per phase (nothing when off)."""
        if self.folder is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / f"uav{uav_id}.json").write_text(
            json.dumps({"loops": self.loops, "batches": self.batches, "ns": self.ns})
        )
