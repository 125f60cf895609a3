"""The cyclic garbage collector held off while a command builds its start-up heap.

A ``swarm sim`` imports ~350 modules (numpy, fcl, mcap, ~90 of swarmnet's) and builds its
scenario and recorder before the first loop: a heap that only grows, where the collector
found nothing to free but ran 55 times (4 of them over the older generations) and took
22-83 ms of the start-up (``gc.callbacks``, forest9_3d and its 10 s multirotor run, load
3-50; docs/benchmarks.md, "session 12, C"). In the loop it ran 3-4 times (1.5-2 ms),
traversing that start-up heap again in its older generations.

So the command runs its start-up with the collector off, and before the first loop moves
what it built into the permanent generation (``gc.freeze``), where the collector no longer
looks, and turns it back on: the loop's own cycles are collected as before. At the end the
frozen objects go back to the collector (``gc.unfreeze``) for callers that go on in the same
process (tests, ``python -m cli`` inside another program); the ``swarm`` script itself ends
with ``os._exit`` (``cli.main.end_process``). Nothing a run writes depends on when cycles
are freed: the recorder and every file are closed explicitly.
"""

from __future__ import annotations

import gc
from types import TracebackType


class StartUpHeap:
    """``with StartUpHeap() as heap: ...build...; heap.loop_starts(); ...run...``."""

    def __init__(self) -> None:
        self._was_enabled = gc.isenabled()
        # Objects someone else froze stay theirs: freeze (and unfreeze) only from none.
        self._may_freeze = gc.get_freeze_count() == 0
        self._frozen = False

    def __enter__(self) -> StartUpHeap:
        gc.disable()
        return self

    def loop_starts(self) -> None:
        """The start-up heap is built: out of the collector's sight, collector back on."""
        if self._may_freeze and not self._frozen:
            gc.freeze()
            self._frozen = True
        if self._was_enabled:
            gc.enable()

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._frozen:
            gc.unfreeze()
        if self._was_enabled:
            gc.enable()
