"""What a UAV process publishes besides nothing at all: its frame, its truth, its stats.

``UavPublisher`` encodes and puts a UAV's ``TxFrame`` (to the radio), the ``TruthState`` of
every loop (to the recorder, the launcher and the dashboard; kept in a ``TruthBuffer`` for the
repeat after an outage) and its ``UavStats``, on keys built once (a key is checked and
formatted per call otherwise: three times a loop in every process).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from swarmnet.core.geometry import ObstacleField
from swarmnet.node import UavNode
from swarmnet.runtime.inbox_guard import InboxHealth
from swarmnet.runtime.lost_link import TruthBuffer
from swarmnet.runtime.uav_truth import truth_state
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.base import Bus
from swarmnet.transport.messages import TxFrame, UavStats

_log = logging.getLogger("swarmnet.runtime.uav")


@dataclass
class UavPublisher:
    """Puts one UAV's frames, truths and stats on ``bus`` (module docstring)."""

    bus: Bus
    run: str
    uav_id: int
    truths: TruthBuffer
    inbox_health: InboxHealth = field(default_factory=InboxHealth)
    stats_seq: int = 0
    _frame_key: str = field(init=False)
    _truth_key: str = field(init=False)
    _stats_key: str = field(init=False)

    def __post_init__(self) -> None:
        self._frame_key = keys.tx_odom(self.run, self.uav_id)
        self._truth_key = keys.truth(self.run, self.uav_id)
        self._stats_key = keys.uav_stats(self.run, self.uav_id)

    def frame(self, frame: TxFrame) -> None:
        """This loop's broadcast, to the radio."""
        self.bus.put(self._frame_key, codec.encode(frame))

    def truth(
        self, node: UavNode, obstacles: ObstacleField, k: int, dt: float, health: str,
        rejected: int,
    ) -> None:  # fmt: skip
        """The true state after loop ``k``; ``rejected``: the inbox's refusals so far (a
        growing count makes the health ``rejecting``)."""
        health = self.inbox_health.update(rejected, k * dt) or health
        try:
            payload = codec.encode(truth_state(node, obstacles, k, dt, health))
        except validate.Rejected as e:  # a diverged state (NaN): say so, keep the process up
            _log.warning("uav %d: truth of loop %d not sent: %s", self.uav_id, k, e)
            return
        self.bus.put(self._truth_key, payload)
        self.truths.add(k, payload)

    def truths_again(self, payloads: list[bytes]) -> None:
        """Kept truths, once more (what a dead router may have swallowed)."""
        for payload in payloads:
            self.bus.put(self._truth_key, payload)

    def stats(self, stats: UavStats) -> None:
        """A timing report (its ``seq`` is this publisher's count)."""
        self.bus.put(self._stats_key, codec.encode(stats))
        self.stats_seq += 1
