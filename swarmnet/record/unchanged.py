"""Whether a loop's id lists are the ones of the loop before (then their text is too).

A swarm whose neighbour tables and "heard" sets do not change between two loops (every UAV in
range of every other over a lossless radio: forest9_3d's 9 and 100 UAVs, every loop) writes
the same ``/swarm/neighbours`` body and the same radio-graph lines (only the positions move),
so the recorder formats them once and reuses the text (``RunRecorder``): at 9 UAVs that was
~40 % of the recording.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarmnet.record.link_keys import IdLists

Lists = IdLists | Mapping[int, Sequence[int]] | None


def _snapshot(lists: Lists) -> Any:
    """What ``lists`` holds, comparable with ``_equal``: the arrays of ``IdLists`` (kept, not
    copied: the recorder's callers pass new arrays every loop), a dict's items as tuples."""
    if lists is None or isinstance(lists, IdLists):
        return lists
    return tuple((u, tuple(ids)) for u, ids in lists.items())


def _equal(a: Any, b: Any) -> bool:
    if isinstance(a, IdLists) and isinstance(b, IdLists):
        return a.equals(b)
    if isinstance(a, IdLists) or isinstance(b, IdLists):
        return False
    return bool(a == b)


class Unchanged:
    """``same(...)``: were this loop's known UAVs and id lists exactly the loop before's?"""

    def __init__(self) -> None:
        self._last: tuple[Any, ...] | None = None

    def same(self, path: str, known: np.ndarray, table: Lists, heard: Lists) -> bool:
        """``path``: how the recorder formats this loop (a small swarm's dicts or arrays);
        ``known``: the ids with a finite position, ascending; ``table``/``heard`` as given to
        the recorder (``IdLists`` or dicts, which must not change after the call)."""
        now = (path, known.tobytes(), _snapshot(table), _snapshot(heard))
        last, self._last = self._last, now
        return (
            last is not None
            and last[0] == now[0]
            and last[1] == now[1]
            and _equal(last[2], now[2])
            and _equal(last[3], now[3])
        )
