"""Wire message types: what travels on the bus, as frozen dataclasses.

The codec (``swarmnet.transport.codec``) turns these into versioned msgpack maps and back, and
is the one place that validates them (types, finiteness, ranges), so that a message built here
and a message decoded from the network obey the same limits.

The sender ids (``MAX_UAV_ID``, ``RADIO_ID``, ...) live in ``swarmnet.transport.ids``, with
what a frame's check needs, and are re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass

from swarmnet.core.types import Odometry, Vec3
from swarmnet.transport.ids import (
    CLOCK_ID,
    CONTROL_ID,
    MAX_UAV_ID,
    RADIO_ACTIONS,
    RADIO_ID,
    SUPERVISOR_ID,
    ControlValue,
)


@dataclass(frozen=True, slots=True)
class TxFrame:
    """What a UAV hands to the radio on ``swarm/<run>/<uav>/tx/odom``.

    ``true_position`` is the PHY header: the sender's *true* position, which the radio needs to
    decide range and loss. The radio strips it; receivers only ever see ``odometry`` (the
    sender's own noisy estimate).
    """

    odometry: Odometry
    true_position: Vec3

    @property
    def uav_id(self) -> int:
        """The sender (the odometry's UAV)."""
        return self.odometry.uav_id

    @property
    def seq(self) -> int:
        """The odometry's sequence number."""
        return self.odometry.seq

    @property
    def stamp(self) -> float:
        """The odometry's stamp, s."""
        return self.odometry.stamp


@dataclass(frozen=True, slots=True)
class RxBatch:
    """What the radio delivers to one receiver on ``swarm/<run>/<uav>/rx`` per emulator tick.

    ``receiver`` is the UAV the batch is addressed to (the key's uav segment); the sender is
    always the radio (``RADIO_ID``). ``seq`` counts batches per receiver; ``stamp`` is when the
    radio sent it.

    ``due`` is empty when the batch is delivered on arrival (``swarm sim``, lockstep: the
    radio put it at its delivery time). A realtime radio sends each entry *ahead*, as soon as
    it is decided, with its delivery time in ``due`` (one per entry, simulated seconds); the
    receiver's ``swarmnet.radio.release.ReleaseQueue`` holds it until then (docs/radio.md).
    """

    receiver: int
    seq: int
    stamp: float
    odometry: tuple[Odometry, ...]
    due: tuple[float, ...] = ()

    @property
    def uav_id(self) -> int:
        """The sender id carried in the header: always the radio."""
        return RADIO_ID


@dataclass(frozen=True, slots=True)
class TruthState:
    """Ground truth of one UAV on ``swarm/<run>/<uav>/truth`` (dashboard and recorder only).

    The optional fields are what the dashboard shows per UAV; ``None`` means "not known"
    (e.g. no neighbour in range), never a sentinel like ``inf``.
    """

    uav_id: int
    seq: int
    stamp: float
    position: Vec3
    velocity: Vec3
    neighbours: int | None = None
    nearest_neighbour_m: float | None = None
    nearest_obstacle_m: float | None = None
    neighbour_age_s: float | None = None
    """Age of the newest neighbour odometry the UAV holds, in seconds."""
    health: str | None = None
    """Short free-form process state, e.g. ``"ok"``, ``"overrun"``, ``"mpc-fallback"``."""
    odom_position: Vec3 | None = None
    """The odometry position the UAV broadcast this loop (what it believed), for recordings."""
    neighbour_ids: tuple[int, ...] | None = None
    """Ids in the UAV's neighbour table after the loop, sorted."""
    heard_ids: tuple[int, ...] | None = None
    """Ids whose new odometry arrived during the loop, sorted (the loop's radio graph)."""


@dataclass(frozen=True, slots=True)
class ClockTick:
    """Lockstep clock authority on ``swarm/<run>/clock``: advance simulated time to ``t``.

    ``live`` (lockstep) lists the UAVs the authority expects this tick, sorted: the radio
    waits for a frame from each of them before it decides the tick, and a UAV that is not
    listed has been declared dead. A tick may be re-sent with a shorter ``live`` when a UAV
    was dropped mid-tick. ``epoch`` (realtime start) is the wall time (Unix seconds) of
    simulated time 0, so every process of a realtime run shares one time base.
    """

    tick: int
    t: float
    live: tuple[int, ...] | None = None
    epoch: float | None = None

    @property
    def uav_id(self) -> int:
        """The sender: the clock authority."""
        return CLOCK_ID


@dataclass(frozen=True, slots=True)
class ClockAck:
    """A UAV's acknowledgement that it has finished ``tick`` (simulated time ``t``)."""

    uav_id: int
    tick: int
    t: float = 0.0


@dataclass(frozen=True, slots=True)
class UavStats:
    """A UAV process's timing report on ``swarm/<run>/<uav>/stats`` (~1 Hz and at its end).

    ``age_hist`` counts the odometry ages (sender's stamp to arrival in this process) in the
    bins of ``swarmnet.runtime.timing.AGE_BIN_EDGES_MS``; ``final`` marks the last report.
    """

    uav_id: int
    seq: int
    stamp: float
    pid: int
    loops: int
    overruns: int
    age_hist: tuple[int, ...] = ()
    rejected: int = 0
    final: bool = False


@dataclass(frozen=True, slots=True)
class RadioStats:
    """The radio's counters on ``swarm/<run>/radio/stats`` (~1 Hz and at its end; a realtime
    radio also sends them every 0.25 s without ``links``).

    ``counters`` are ``RadioChannel.counters`` and ``rejects`` the reject counts by reason,
    both as sorted ``(name, count)`` pairs (immutable, so the message stays hashable).
    """

    seq: int
    stamp: float
    counters: tuple[tuple[str, int], ...]
    rejects: tuple[tuple[str, int], ...] = ()
    final: bool = False
    links: tuple[tuple[int, int, tuple[int, ...]], ...] = ()
    """Per-link counters ``(sender, receiver, counts)``, counts in
    ``swarmnet.radio.relay_decide.LINK_KEYS`` order (sent, delivered, dropped_<reason>...); at most
    ``validate.MAX_BATCH`` links; empty in the counters-only messages (the rows are those of
    the last message that had any)."""

    @property
    def uav_id(self) -> int:
        """The sender: the radio."""
        return RADIO_ID


@dataclass(frozen=True, slots=True)
class RadioControl:
    """A live change of the radio channel on ``swarm/<run>/radio/ctl`` (``swarm radio ctl``).

    ``action`` is one of ``RADIO_ACTIONS``; ``groups`` is used by ``partition``, ``uav`` by
    ``blackout`` and ``changes`` (dotted ``[radio]`` keys, e.g. ``("loss.iid_p", 0.3)``) by
    ``set``. The radio answers with a ``RunEvent`` (kind ``radio``) on ``swarm/<run>/events``
    whose detail starts with ``ctl <seq>:``, saying what it applied or why it refused.
    """

    seq: int
    stamp: float
    action: str
    groups: tuple[tuple[int, ...], ...] = ()
    uav: int | None = None
    changes: tuple[tuple[str, ControlValue], ...] = ()

    @property
    def uav_id(self) -> int:
        """The sender: a controller."""
        return CONTROL_ID


@dataclass(frozen=True, slots=True)
class RunEvent:
    """Something the launcher saw (``lost``, ``dropped``, ``exited``) on ``swarm/<run>/events``.

    ``subject`` is the UAV the event is about (``None`` for the run as a whole); the sender
    is always the supervisor.
    """

    seq: int
    stamp: float
    kind: str
    subject: int | None
    detail: str = ""

    @property
    def uav_id(self) -> int:
        """The sender: the supervisor."""
        return SUPERVISOR_ID


Message = (
    Odometry | TxFrame | RxBatch | TruthState | ClockTick | ClockAck | UavStats | RadioStats
    | RunEvent | RadioControl
)  # fmt: skip
"""Every type the codec encodes."""

__all__ = [
    "CLOCK_ID",
    "CONTROL_ID",
    "MAX_UAV_ID",
    "RADIO_ACTIONS",
    "RADIO_ID",
    "SUPERVISOR_ID",
    "ClockAck",
    "ClockTick",
    "ControlValue",
    "Message",
    "Odometry",
    "RadioControl",
    "RadioStats",
    "RunEvent",
    "RxBatch",
    "TruthState",
    "TxFrame",
    "UavStats",
]
