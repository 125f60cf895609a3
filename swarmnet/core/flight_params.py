"""The flight stack's parameters, apart from the stack itself (``swarmnet.core.flight``).

Every scenario holds a ``FlightParams`` (``Scenario.flight``), a kinematic one too; defined
here, a kinematic ``swarm sim`` builds it from the stages' parameter classes without
importing the flight stack, the MPC tracker and its OSQP driver, which it never flies
(4-5 ms of own import time on a calm host; docs/benchmarks.md, "session 12, C").
``swarmnet.core.flight`` re-exports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from swarmnet.core.control import ControlParams
from swarmnet.core.dynamics import MultirotorParams, WindParams
from swarmnet.core.mpc_params import PRESETS, MpcParams


@dataclass(frozen=True)
class FlightParams:
    """Rates, MPC preset and the nested parameters of every stage."""

    physics_rate_hz: float = 200.0
    mpc_rate_hz: float = 10.0
    preset: str = "medium"
    yaw: float = 0.0  # rad, heading held by the controller
    multirotor: MultirotorParams = field(default_factory=MultirotorParams)
    wind: WindParams = field(default_factory=WindParams)
    control: ControlParams = field(default_factory=ControlParams)
    mpc: MpcParams = field(default_factory=MpcParams)

    def __post_init__(self) -> None:
        for name in ("physics_rate_hz", "mpc_rate_hz"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        ratio = self.physics_rate_hz / self.mpc_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"mpc_rate_hz: must divide physics_rate_hz ({self.physics_rate_hz}) into a "
                f"whole number of steps, got {self.mpc_rate_hz}"
            )
        if self.preset not in PRESETS:
            names = ", ".join(repr(n) for n in PRESETS)
            raise ValueError(f"preset: must be one of {names}, got {self.preset!r}")
        if not math.isfinite(self.yaw):
            raise ValueError(f"yaw: must be finite, got {self.yaw}")
