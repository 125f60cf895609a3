"""The MPC tracker's parameters: per-axis limits, the speed presets, horizon and weights."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class AxisLimits:
    """Box limits on one axis: |v| <= v_max, |a| <= a_max, |jerk| <= j_max."""

    v_max: float
    a_max: float
    j_max: float

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "j_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")


# (horizontal, vertical) limits. Horizontal values are the MRS presets. Vertical speed is
# lower for medium/fast: descending faster than ~2-3 m/s through the own downwash risks the
# vortex ring state, and climbing fast eats the thrust margin the attitude loop needs.
PRESETS: dict[str, tuple[AxisLimits, AxisLimits]] = {
    "slow": (AxisLimits(1.0, 1.0, 20.0), AxisLimits(1.0, 1.0, 20.0)),
    "medium": (AxisLimits(4.0, 2.0, 40.0), AxisLimits(2.0, 2.0, 40.0)),
    "fast": (AxisLimits(8.0, 4.0, 60.0), AxisLimits(3.0, 3.0, 60.0)),
}


@dataclass(frozen=True)
class MpcParams:
    """Horizon, weights and solver settings (limits come from the preset)."""

    horizon_steps: int = 40
    step_s: float = 0.2
    weight_position: float = 1.0
    weight_velocity: float = 0.5
    weight_acceleration: float = 0.2
    weight_jerk: float = 0.005
    eps: float = 1e-3  # OSQP absolute and relative tolerance
    max_iter: int = 400
    # Weights when tracking a moving setpoint (set_goal with a velocity). The reference is
    # extrapolated at constant velocity, so a setpoint that turns or slows is followed only
    # through the position error; a small acceleration weight lets that error stay small.
    track_weight_position: float = 10.0
    track_weight_velocity: float = 1.0
    track_weight_acceleration: float = 0.02
    track_weight_jerk: float = 0.002
    # A velocity command moves its setpoint for this long, then the point reached is held:
    # a stale command (no refresh, e.g. a stalled swarm loop) cannot carry the UAV further
    # than velocity * timeout plus the braking distance. 1 s = 9 missed 10 Hz loops.
    feedforward_timeout_s: float = 1.0
    # When no constraint binds, the plan is the QP's exact optimum -H^-1 q (one 40 x 40
    # product), and OSQP is asked only when it would leave the box (about one solve in ten
    # on the worlds): ADMM to eps costs ~0.2 ms an axis and stops short of the optimum.
    exact_when_free: bool = True

    def __post_init__(self) -> None:
        if self.horizon_steps < 2:
            raise ValueError(f"horizon_steps: must be >= 2, got {self.horizon_steps}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter: must be >= 1, got {self.max_iter}")
        for name in (
            "step_s", "weight_position", "weight_jerk", "eps",
            "track_weight_position", "track_weight_jerk",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        for name in (
            "weight_velocity", "weight_acceleration", "track_weight_velocity",
            "track_weight_acceleration", "feedforward_timeout_s",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be >= 0, got {value}")
