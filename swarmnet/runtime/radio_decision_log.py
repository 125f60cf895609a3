"""The radio's measurement mode (``RadioConfig.decision_log``): every decision and put, to CSV.

Tests join the file with the UAVs' ``probe_log`` (``swarmnet.runtime.probe``) to measure the
delay excess and to prove Zenoh lost nothing. Kept apart from ``swarmnet.runtime.radio``: a
radio that does not measure never builds one.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

from swarmnet.radio.channel import Delivery
from swarmnet.runtime.clock import RealtimeClock
from swarmnet.transport.messages import RxBatch, TxFrame


@dataclass
class DecisionLog:
    """When each frame reached the radio, what was decided for it and when each batch went out
    (simulated time of ``clock``); ``write`` puts them in ``path`` and ``<path>.puts.csv``."""

    path: Path
    clock: RealtimeClock
    _decisions: list[tuple[int, int, int, float, float, float, str]] = field(default_factory=list)
    _arrived: dict[tuple[int, int], float] = field(default_factory=dict)
    _puts: list[tuple[int, int, float, float]] = field(default_factory=list)

    def on_frame(self, frame: TxFrame) -> None:
        """The relay heard ``frame`` (on Zenoh's thread)."""
        # Measurement: when the frame reached the radio (handler time, simulated clock).
        self._arrived[(frame.uav_id, frame.seq)] = self.clock.now()

    def on_decision(self, frame: TxFrame, receiver: int, d: Delivery) -> None:
        """The channel decided ``frame`` for ``receiver``: delivery times or drop reason."""
        outcome = " ".join(repr(at) for at in d.deliver_at) if d.reason is None else d.reason
        arrived = self._arrived.get((frame.uav_id, frame.seq), math.nan)
        now = self.clock.now()
        self._decisions.append(
            (frame.uav_id, receiver, frame.seq, frame.stamp, arrived, now, outcome)
        )

    def on_put(self, batch: RxBatch) -> None:
        """The relay put ``batch`` on Zenoh."""
        self._puts.append((batch.receiver, batch.seq, batch.stamp, self.clock.now()))

    def write(self) -> None:
        """Both CSV files (at exit)."""
        path = self.path
        with path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(
                ["sender", "receiver", "seq", "stamp", "arrived", "decided", "deliver_at_or_reason"]
            )
            writer.writerows(self._decisions)
        with path.with_suffix(".puts.csv").open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["receiver", "batch_seq", "tick", "put_done"])
            writer.writerows(self._puts)
