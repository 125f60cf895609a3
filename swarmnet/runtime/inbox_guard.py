"""A UAV process's inbox under attack: the bounds of its hold, and health that says so.

Three places refuse what a UAV receives, each counting by reason: the codec (malformed
payloads, a sender that is not the key's), the hold of sent-ahead odometry
(``swarmnet.radio.release.ReleaseQueue``: delivery times too far ahead, unknown senders, one
sender's share full) and the neighbour table (``swarmnet.core.agent``: stamps out of the
window, ``seq`` jumps). ``inbox_rejects`` sums them for ``UavStats.rejected``; ``InboxHealth``
turns a growing sum into the health ``rejecting`` that the truth message carries and the
dashboard shows next to the UAV (a UAV being flooded used to say ``ok``).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from swarmnet.core.agent import SwarmAgent
from swarmnet.radio.release import ReleaseQueue
from swarmnet.scenario import Scenario
from swarmnet.transport.rejects import RejectCounter

HOLD_MARGIN_S = 0.1
"""Added to the neighbour timeout in the bound on how far ahead an entry may be due."""
REJECTING = "rejecting"
"""The health of a UAV whose inbox refused something in the last ``window_s``."""


def bounded_hold(scenario: Scenario) -> ReleaseQueue:
    """The hold of a UAV of ``scenario``, bounded so that no honest entry is refused.

    Due at most ``neighbour_timeout_s + HOLD_MARGIN_S`` after arrival: an entry due later is
    older than the neighbour timeout when delivered (it was stamped before it arrived), so the
    agent would drop it anyway; that holds whatever delay the radio is set to, live changes
    included. Per sender: every one of its frames in that span, twice (the radio duplicates at
    most once), plus room for rounding.
    """
    ahead = scenario.swarm.neighbour_timeout_s + HOLD_MARGIN_S
    per_sender = 2 * math.ceil(ahead / scenario.swarm.loop_period_s) + 16
    return ReleaseQueue(
        max_ahead_s=ahead, per_sender=per_sender, senders=frozenset(scenario.uav_ids)
    )


def inbox_rejects(codec: RejectCounter, hold: ReleaseQueue, agent: SwarmAgent) -> Counter[str]:
    """Every refusal of this UAV's inbox by reason (codec, hold and neighbour table)."""
    total: Counter[str] = Counter(codec.snapshot())
    total.update({k: v for k, v in hold.rejected.items() if v})
    total.update({k: v for k, v in agent.rejected.items() if v})
    return total


@dataclass
class InboxHealth:
    """``rejecting`` while the refusal count grew within the last ``window_s``."""

    window_s: float = 1.0
    _total: int = 0
    _grew_at: float = -math.inf

    def update(self, total: int, now: float) -> str | None:
        """Feed the current total at ``now``; ``REJECTING`` or ``None`` (nothing to say)."""
        if total > self._total:
            self._total, self._grew_at = total, now
        return REJECTING if now - self._grew_at < self.window_s else None
