"""The batch engine's "joined" and "lost" events, as dicts only when somebody reads them.

Every loop some UAVs hear a neighbour for the first time and some tables drop one; each is an
event of ``SimResult.events`` (and of the recording's ``/swarm/events``), one dict
(``event_dict``) apiece. A recorded run needs them loop by loop (the recorder writes them as
they come, ``RunRecorder.record_events``); a run without a recording (``swarm sim`` without
``--out``, a sweep) never reads them, and at 1000 UAVs making them cost 0.59-0.72 s of a
13-14 s ``simulate()`` (266,552 events in 20 s of flight; docs/benchmarks.md, session 12).
So without a recorder each loop's events stay three small arrays, with the place in the
event list where the dicts would have gone, and ``LoopEvents.merged`` makes the list the eager
path would have made, in the same order, when ``SimResult.events`` is first read.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np

from swarmnet.record.loop_text import event_dict
from swarmnet.sim.radio import Delivered
from swarmnet.sim.tables import Entries

_NAMES = ("joined", "lost")


def loop_order(
    rank: np.ndarray, got: Delivered, joined: np.ndarray, lost: Entries
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """This loop's events in their order, as (receiver, kind: 0 joined / 1 lost, neighbour's
    rank): UAV by UAV (receiver rank order, ``uav_ids`` order), each UAV's joined ones (as it
    heard them) before its lost ones (as its table held them); None without any."""
    if not len(joined) and not len(lost.receiver):
        return None
    receiver = np.concatenate([got.receiver[joined], lost.receiver])
    kind = np.concatenate([np.zeros(len(joined), np.int64), np.ones(len(lost.receiver), np.int64)])
    neighbour = np.concatenate([rank[got.sender[joined]], lost.sender])
    by = np.lexsort((np.arange(len(receiver)), kind, receiver))
    return receiver[by], kind[by], neighbour[by]


def loop_dicts(
    t: float,
    ids: list[int],
    details: list[str],
    order: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> Iterator[dict[str, Any]]:
    """The events of ``loop_order`` as dicts; ``details[r]`` names the neighbour of rank ``r``."""
    receiver, kind, neighbour = order
    for r, what, nr in zip(receiver.tolist(), kind.tolist(), neighbour.tolist(), strict=True):
        yield event_dict(t, _NAMES[what], ids[r], details[nr])


class LoopEvents:
    """Every loop's joined and lost events of a run without a recorder, kept as arrays with
    where they stand in the run's event list; ``merged`` makes them dicts in that place."""

    def __init__(self, ids: list[int], details: list[str]) -> None:
        self._ids = ids
        self._details = details
        self._loops: list[tuple[int, float, tuple[np.ndarray, np.ndarray, np.ndarray]]] = []

    def add(self, at: int, t: float, order: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        """Keep one loop's events, due at index ``at`` of the event list (its length then)."""
        self._loops.append((at, t, order))

    def merged(self, events: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """``events`` (every other event of the run) with the kept ones in their places."""
        out: list[dict[str, Any]] = []
        done = 0
        for at, t, order in self._loops:
            out.extend(events[done:at])
            done = at
            out.extend(loop_dicts(t, self._ids, self._details, order))
        out.extend(events[done:])
        return out
