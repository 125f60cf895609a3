"""The radio process's options (``swarm radio``) and how K radio shards share the receivers.

Separate from ``swarmnet.runtime.radio`` so the launcher's layout and the command line can
name a shard's token or build a ``RadioConfig`` without the process (``docs/scale-out.md``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swarmnet.radio.coalesce import LEAD_S
from swarmnet.runtime.timing import RX_WINDOW_S

RELEASE_AT = ("receiver", "radio")


@dataclass(frozen=True)
class RadioConfig:
    """How a radio process runs (``swarm radio`` options)."""

    run: str
    lockstep: bool = False
    rate_hz: float = 100.0
    """Realtime emulator tick rate."""
    stats_period_s: float = 1.0
    """Counters with the per-link rows, this often and at the end."""
    counts_period_s: float = 0.25
    """Realtime: the counters alone (no link rows, cheap) in between, so a radio killed
    without its final stats loses at most this long of its counts."""
    linger_s: float = 1.0
    """Realtime: keep relaying this long past the scenario's end (late frames)."""
    start_timeout_s: float = 60.0
    """Realtime: start without the missing processes after this long; lockstep: give up."""
    start_delay_s: float = 0.5
    """Realtime: the epoch lies this far after the start decision (the tick must arrive)."""
    await_services: tuple[str, ...] = ()
    """Realtime: service tokens (``keys.service_alive``) to wait for besides the UAVs."""
    silence_timeout_s: float = 30.0
    """Lockstep: no tick and no frame for this long means the run is gone."""
    watch_pid: int | None = None
    decision_log: Path | None = None
    """Write every channel decision to this CSV file at exit (measurement mode)."""
    epoch: float | None = None
    """Realtime: the run's epoch, known already (a radio restarted by the supervisor): tick on
    that timeline at once instead of waiting for the UAVs and starting a run."""
    release_at: str = "receiver"
    """Realtime: ``"receiver"`` sends deliveries ahead with their times for the UAV to hold;
    ``"radio"`` puts each when it falls due (see the module docstring)."""
    shard: int = 0
    shards: int = 1
    """This process is shard ``shard`` of ``shards`` (see the module docstring)."""
    batch_lead_s: float | None = LEAD_S
    """Realtime, ``release_at="receiver"``: put a receiver's late entries once a loop, this
    long (plus up to a tick) before it steps (``swarmnet.radio.coalesce``); ``None``: every
    tick's decisions at once."""
    uav_rx_window_s: float = RX_WINDOW_S
    """The UAVs' ``--rx-window`` (their step phases follow from it)."""

    def __post_init__(self) -> None:
        if not 1 <= self.shards <= 1024:
            raise ValueError(f"shards: must be in 1..1024, got {self.shards}")
        if not 0 <= self.shard < self.shards:
            raise ValueError(f"shard: must be in 0..{self.shards - 1}, got {self.shard}")
        if not 0 < self.rate_hz <= 10_000:
            raise ValueError(f"rate_hz: must be in (0, 10000], got {self.rate_hz}")
        if self.release_at not in RELEASE_AT:
            raise ValueError(f"release_at: must be receiver or radio, got {self.release_at!r}")


def shard_share(uav_ids: tuple[int, ...], shard: int, shards: int) -> frozenset[int]:
    """The receivers shard ``shard`` of ``shards`` decides for: every ``shards``-th UAV."""
    return frozenset(uav for i, uav in enumerate(uav_ids) if i % shards == shard)


def shard_token(shard: int, shards: int) -> str:
    """The service token of a radio shard: ``radio`` unsharded, ``radio<k>`` sharded."""
    return "radio" if shards == 1 else f"radio{shard}"
