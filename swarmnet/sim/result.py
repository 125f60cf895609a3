"""What a simulation returns, shared by both engines: ``SimResult`` and its small helpers."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmnet.core import metrics as m
from swarmnet.radio.channel import RadioChannel
from swarmnet.record.loop_text import event_dict as event_dict  # the engines import it here
from swarmnet.scenario import Scenario

RUN_ID = "sim"


@dataclass
class SimResult:
    """Everything a run produced: arrays for analysis, metrics for ``metrics.json``.

    ``events`` may be given as a function that makes the list: the batch engine without a
    recorder makes its neighbour events only when they are first read
    (``swarmnet.sim.neighbour_events``)."""

    scenario: Scenario
    trajectory: m.Trajectory
    t: np.ndarray
    metrics: dict[str, Any]
    _events: list[dict[str, Any]] | Callable[[], list[dict[str, Any]]] = field(
        default_factory=list, repr=False
    )

    @property
    def events(self) -> list[dict[str, Any]]:
        """The run's events in order (``event_dict``): safety, radio, joined and lost."""
        if callable(self._events):
            self._events = self._events()
        return self._events

    @property
    def positions(self) -> np.ndarray:
        """(T, N, 3) true positions."""
        return self.trajectory.positions

    @property
    def failed_safety(self) -> bool:
        """True if the flight collided or penetrated an obstacle."""
        return bool(self.metrics["collisions"] or self.metrics["obstacle_penetrations"])


def t_axis(scenario: Scenario) -> np.ndarray:
    """Time of each recorded state: the end of loop k, (k + 1) * dt."""
    return np.arange(1, scenario.loops + 1) * scenario.swarm.loop_period_s


def radio_counters(channel: RadioChannel, rejected: int) -> dict[str, int]:
    """The channel's counters plus the relay's rejected frames, for ``metrics.radio``."""
    counters = dict(sorted(channel.counters.items()))
    counters["rejected"] = rejected
    return counters


Progress = Callable[[int, int], None]
"""Called as ``progress(loops_done, loops_total)``."""
