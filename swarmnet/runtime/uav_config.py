"""How one ``swarm uav`` process runs (the CLI's options; the scenario comes separately)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from swarmnet.runtime.timing import RX_WINDOW_S


@dataclass(frozen=True)
class UavConfig:
    """How one ``swarm uav`` process runs: its run id, clock mode and time-outs (the CLI's
    options; the scenario itself comes separately)."""

    run: str
    lockstep: bool = False
    start_timeout_s: float = 60.0
    """How long to wait for the start tick (realtime) or tick 0 (lockstep)."""
    silence_timeout_s: float = 30.0
    """Lockstep: no tick or batch for this long means the authority or the radio is gone."""
    watch_pid: int | None = None
    """Stop when this process (the launcher) is gone."""
    rx_window_s: float = RX_WINDOW_S
    """Realtime: how long after its broadcast a loop collects deliveries before it steps
    (capped at half the loop period)."""
    probe_log: Path | None = None
    """Measurement: write every odometry delivered to this CSV file at exit (``PROBE_COLUMNS``,
    times in simulated seconds)."""
