"""What a UAV refuses to take into its neighbour table: the bounds every receiver applies.

``SwarmAgent`` (``swarmnet.core.agent``) and the simulator's tables (``swarmnet.sim.tables``)
check each delivery against these; kept apart so that the simulator reads them without
importing the agent (and the flocking and reach-guard code it comes with).
"""

from __future__ import annotations

FUTURE_TOLERANCE_S = 0.25
"""How far past the receiver's ``now`` a stamp may be: realtime processes run the same epoch,
but a receiver can be a loop or two behind its neighbours (a late loop)."""
SEQ_SLACK = 2
"""Extra ``seq`` steps allowed beyond one per loop of stamp time (rounding of stamps)."""
REJECT_REASONS = ("stale", "future", "seq_jump")
"""Why a delivery is refused, in the order the counters are kept."""
