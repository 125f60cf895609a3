"""A realtime UAV process's side of ``lost_link``: what it does when its radio goes and comes.

``follow_link`` turns the UAV deaf (hover where it is, or continue) when ``LinkWatch`` says
no batch came for the timeout, and back to its goal when batches come again;
``TruthRepeats`` gives the truth messages to publish again after an outage (what a dead
router may have swallowed). ``swarmnet.runtime.lost_link`` has the rules and the why.
"""

from __future__ import annotations

import logging
import math

from swarmnet.core.types import Vec3
from swarmnet.faults import LostLinkParams
from swarmnet.node import UavNode
from swarmnet.runtime.lost_link import LinkWatch, TruthBuffer
from swarmnet.scenario import Scenario

_log = logging.getLogger("swarmnet.runtime.uav")


def follow_link(
    node: UavNode, link: LinkWatch, params: LostLinkParams, goal: Vec3 | None, t: float
) -> None:
    """Deaf at ``t``: aim at the held position (``hover``); heard again: at ``goal``."""
    own = node.odometry
    assert own is not None
    change = link.update(t, own.position)
    if change == "deaf":
        _log.warning(
            "uav %d: no radio batch for %g s at t=%.1f: deaf, %s",
            node.uav_id, params.timeout_s, t, params.action,
        )  # fmt: skip
        if link.hold is not None:
            node.agent.goal = link.hold
    elif change == "resumed":
        node.agent.goal = goal


REPEAT_AGAIN_S = 1.5
"""The repeat of an outage's truths goes out once more this long after the radio came back. A
restarted router takes its clients (this UAV, its radio shard) back before its link to the rest
of the mesh is up, so the first repeat can reach the radio's router and not the recorder's (a
mesh run lost 11 loops of two UAVs so). The recorder keeps the first copy of a sample, so the
second costs only its bytes."""


class TruthRepeats:
    """When to publish kept truths again: as the radio comes back after an outage, and once
    more ``REPEAT_AGAIN_S`` later."""

    def __init__(self) -> None:
        self._again: tuple[float, int] | None = None
        """(when, first loop) of the second repeat still to go out."""

    def due(
        self, link: LinkWatch, truths: TruthBuffer, scenario: Scenario, uav_id: int, t: float
    ) -> list[bytes]:
        """The truths to publish again at ``t`` (most calls: none)."""
        outage_from = link.take_outage()
        if outage_from is not None:
            # What was put as the router died is lost too: from a second before the outage.
            first = max(0, math.floor((outage_from - 1.0) * scenario.swarm.loop_rate_hz))
            if self._again is not None:
                first = min(first, self._again[1])
            self._again = (t + REPEAT_AGAIN_S, first)
            again = truths.since(first)
            _log.warning("uav %d: radio back at t=%.1f; %d truth(s) again", uav_id, t, len(again))
            return again
        if self._again is not None and t >= self._again[0]:
            first, self._again = self._again[1], None
            return truths.since(first)
        return []
