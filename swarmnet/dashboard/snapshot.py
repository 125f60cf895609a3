"""What the dashboard draws: a ``Snapshot`` of the swarm, plain immutable data.

``SwarmMonitor.snapshot`` builds it from a live run, ``swarmnet.replay`` from a recording;
``swarmnet.dashboard.view.render`` draws it.

Health of a UAV process (``UavRow.health``):

``waiting``  expected (scenario) or announced (liveliness) but no truth message yet;
``alive``    newest truth message younger than ``stale_after_s``;
``stale``    older than that, or its token is still there but data stopped (a frozen process
             keeps its token until the Zenoh lease ends);
``lost``     its liveliness token went away, or (without liveliness) no message for
             ``lost_after_s``. A lost UAV that speaks again is reported as back;
``done``     it flew the scenario's last loop: its token going after that is the end of its
             flight, not a loss.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from swarmnet.core.types import Obstacle, Vec3

__all__ = [
    "ALIVE",
    "BACK",
    "DONE",
    "FINISHED",
    "HEALTHS",
    "JOINED",
    "LEFT",
    "LOST",
    "REJECTED",
    "STALE",
    "WAITING",
    "Event",
    "Snapshot",
    "UavRow",
]

WAITING: Final = "waiting"
ALIVE: Final = "alive"
STALE: Final = "stale"
LOST: Final = "lost"
DONE: Final = "done"
"""It flew the scenario's last loop: its token going and its silence after that are the end
of its flight, not a loss (known only when the monitor has the scenario)."""
HEALTHS: Final = (WAITING, ALIVE, STALE, LOST, DONE)

# Event kinds of the log.
JOINED: Final = "joined"
BACK: Final = "back"
LEFT: Final = "lost"
REJECTED: Final = "rejected"
FINISHED: Final = "done"


@dataclass(frozen=True, slots=True)
class UavRow:
    """One UAV as the dashboard shows it; ``None`` means "not known yet"."""

    uav_id: int
    health: str
    """One of ``HEALTHS``."""
    position: Vec3 | None = None
    speed_mps: float | None = None
    neighbours: int | None = None
    nearest_neighbour_m: float | None = None
    nearest_obstacle_m: float | None = None
    neighbour_age_s: float | None = None
    """Age of the newest neighbour odometry the UAV holds (reported by the UAV)."""
    message_age_s: float | None = None
    """Time since the monitor received this UAV's newest truth message."""
    status: str | None = None
    """The UAV's own short state (``TruthState.health``: ``ok``, ``overrun``, ...)."""
    stamp: float | None = None
    """Simulated time of the newest truth message."""


@dataclass(frozen=True, slots=True)
class Event:
    """One line of the event log; ``count`` > 1 when identical events were coalesced."""

    t: float
    """Seconds since the monitor started (wall clock)."""
    kind: str
    uav_id: int | None
    detail: str
    count: int = 1


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Everything the dashboard draws, at one instant; plain immutable data."""

    run: str
    elapsed_s: float
    """Seconds since the monitor started."""
    uavs: tuple[UavRow, ...]
    """Sorted by id."""
    scenario: str | None = None
    mode: str | None = None
    sim_time_s: float | None = None
    """Newest simulated time any UAV reported."""
    obstacles: tuple[Obstacle, ...] = ()
    goal: Vec3 | None = None
    goal_tolerance_m: float | None = None
    uav_radius_m: float | None = None
    radio: tuple[tuple[str, float], ...] = ()
    """Radio counters as (name, value), in the order the radio sent them."""
    radio_age_s: float | None = None
    rejected: tuple[tuple[str, int], ...] = ()
    """Payloads this monitor rejected, by reason (sorted)."""
    events: tuple[Event, ...] = ()
    """Oldest first."""
    liveliness: bool = False
    """Whether health uses liveliness tokens (a ZenohBus) or message age only."""
    arrived: int | None = None
    """UAVs that have been within the goal's tolerance (None without a goal)."""
    all_arrived_at_s: float | None = None
    """Simulated time at which every UAV flying was there at once (``goal.all_reached_at_s``)."""
    stall_s: float | None = None
    """How long the swarm has now gone without 1 m of progress (``core.liveness``)."""
    longest_stall_s: float | None = None
    """The longest such stall so far (``progress.longest_stall_s`` of the run so far)."""

    def count(self, health: str) -> int:
        """How many UAVs are in ``health``."""
        return sum(1 for row in self.uavs if row.health == health)

    @property
    def rejected_total(self) -> int:
        """Payloads rejected, every reason."""
        return sum(n for _, n in self.rejected)
