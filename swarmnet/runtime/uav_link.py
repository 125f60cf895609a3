"""A realtime UAV process's side of ``lost_link``: what it does when its radio goes and comes.

``follow_link`` turns the UAV deaf (hover where it is, or continue) when ``LinkWatch`` says
no batch came for the timeout, and back to its goal when batches come again;
``truths_to_repeat`` gives the truth messages to publish again after an outage (what a dead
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


def truths_to_repeat(
    link: LinkWatch, truths: TruthBuffer, scenario: Scenario, uav_id: int, t: float
) -> list[bytes]:
    """After an outage that just ended: the kept truths since a second before it (what was
    put as the router died is lost too); otherwise none."""
    outage_from = link.take_outage()
    if outage_from is None:
        return []
    first = max(0, math.floor((outage_from - 1.0) * scenario.swarm.loop_rate_hz))
    again = truths.since(first)
    _log.warning("uav %d: radio back at t=%.1f; %d truth(s) again", uav_id, t, len(again))
    return again
