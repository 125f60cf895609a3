"""Parameters of the swarming controller (Algorithm 1), calibrated to the thesis's Section 4.

Units: Algorithm 1 works in *loop units*: a velocity is the displacement per loop (m/loop),
and every force is a velocity contribution in m/loop. ``loop_distance_m`` bounds the speed:
at 10 Hz, 0.2 m/loop is 2 m/s.

Every dataclass validates in ``__post_init__`` and raises ``ValueError("field: must ..., got x")``;
the scenario loader prefixes the key path (``swarm.separation.distance_m: ...``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from swarmnet.core.validate import non_negative, positive


@dataclass(frozen=True)
class SeparationParams:
    """Push away from every neighbour closer than ``distance_m`` (summed, not averaged).

    Magnitude per neighbour: ``gain * (d - r) / d`` (a linear ramp, which sets the lattice
    edge against cohesion), plus ``safety_gain * (s - r) / s`` below ``safety_distance_m``, a
    steep last-resort term that keeps UAVs apart when obstacles squeeze the swarm, without
    moving the free-space equilibrium (which lies beyond ``safety_distance_m``).

    ``clearance_m``: after the forces, a step that would close on a neighbour by more than
    half of what its distance leaves above ``clearance_m`` is shortened (``neighbour_forces.
    keep_clear``), so two UAVs that both obey it stay ``clearance_m`` apart whatever pushes
    them; 0 turns it off. The forces alone could not promise that in a planar crowd: a UAV
    caught between a tree's barrier and a neighbour was pushed onto the neighbour. The 1.0
    here is a floor: a scenario that does not set it gets the bodies plus six sigmas of a
    pair's odometry drift (``swarmnet.config.clearance``).
    """

    distance_m: float = 4.0
    gain: float = 0.16
    safety_distance_m: float = 1.6
    safety_gain: float = 0.5
    clearance_m: float = 1.0

    def __post_init__(self) -> None:
        positive("distance_m", self.distance_m)
        non_negative("gain", self.gain)
        positive("safety_distance_m", self.safety_distance_m)
        non_negative("safety_gain", self.safety_gain)
        non_negative("clearance_m", self.clearance_m)
        if self.clearance_m >= self.safety_distance_m:
            raise ValueError(
                f"clearance_m: must be < safety_distance_m ({self.safety_distance_m}), "
                f"got {self.clearance_m}"
            )
        if self.safety_distance_m >= self.distance_m:
            raise ValueError(
                f"safety_distance_m: must be < distance_m ({self.distance_m}), "
                f"got {self.safety_distance_m}"
            )


@dataclass(frozen=True)
class CohesionParams:
    """Pull toward the centroid of the neighbours: ``gain * (centroid - p)``.

    Patience: a neighbour more than ``behind_m`` farther from the goal than this UAV, that has
    not got ``progress_m`` closer to the goal than its best for ``patience_s``, no longer
    counts for cohesion. The swarm waits that long for a straggler, not forever: one UAV
    held 12 m back pulls each of 11 others back as hard as the goal pulls them forward
    (``gain * 12 / 11`` against ``navigation.max_m``), and so kept them all waiting.

    The pull is capped at ``max_m`` (twice the loop distance, so a straggler still catches
    up at full speed): linear in the distance, it grew to 1-2.5 m/loop for a UAV left 20-50
    m behind, and pressed it through a wall's safety barrier (at most 2.6, with the
    steer-around adding along the wall). A swarm's own lattice needs a few tenths at most.
    """

    gain: float = 0.05
    max_m: float = 0.4
    patience_s: float = 20.0
    behind_m: float = 4.0
    progress_m: float = 1.0

    def __post_init__(self) -> None:
        non_negative("gain", self.gain)
        positive("max_m", self.max_m)
        positive("patience_s", self.patience_s)
        non_negative("behind_m", self.behind_m)
        positive("progress_m", self.progress_m)


@dataclass(frozen=True)
class AlignmentParams:
    """The neighbours' mean velocity times ``gain``.

    Algorithm 1 cancels the UAV's own velocity (``v + steering`` with ``- v`` inside steering),
    so velocity persists only through alignment; a gain of 1 keeps the swarm's common velocity,
    above 1 the flock accelerates to the loop distance (the self-propelled Boids flock of Fig. 28).
    """

    gain: float = 1.02

    def __post_init__(self) -> None:
        non_negative("gain", self.gain)


@dataclass(frozen=True)
class NavigationParams:
    """Pull toward the common goal, capped at ``max_m``, minus damping (see navigation_force).

    The damping term ``- damping * v`` makes the goal a stable equilibrium: without it an
    alignment gain >= 1 makes the swarm circle the goal forever.
    """

    gain: float = 0.02
    max_m: float = 0.05
    damping: float = 0.3
    standoff_m: float = 1.0

    def __post_init__(self) -> None:
        non_negative("gain", self.gain)
        non_negative("standoff_m", self.standoff_m)
        positive("max_m", self.max_m)
        non_negative("damping", self.damping)


@dataclass(frozen=True)
class ObstacleParams:
    """Repulsion from every obstacle surface within ``range_m`` plus a steer-around term.

    Repulsion per obstacle: ``gain * ((range - dist) / range) ** 2`` along the outward normal,
    plus ``safety_gain * (s - dist) / s`` closer than ``safety_distance_m`` (a barrier that
    neighbours pressing from behind cannot overcome). Steer-around: when the way ahead is
    blocked, ``tangential_gain`` times the ramp, sideways along the surface, so pure repulsion
    cannot deadlock in front of a wall (which side: see ``obstacle_steering.obstacle_force``).
    """

    range_m: float = 3.0
    gain: float = 0.6
    safety_distance_m: float = 1.2
    safety_gain: float = 2.0
    tangential_gain: float = 1.5
    lookahead_m: float = 8.0
    follow_speed_m: float = 0.02
    tie_band_m: float = 0.5

    def __post_init__(self) -> None:
        positive("range_m", self.range_m)
        non_negative("gain", self.gain)
        positive("safety_distance_m", self.safety_distance_m)
        non_negative("safety_gain", self.safety_gain)
        non_negative("tangential_gain", self.tangential_gain)
        positive("lookahead_m", self.lookahead_m)
        non_negative("follow_speed_m", self.follow_speed_m)
        non_negative("tie_band_m", self.tie_band_m)


@dataclass(frozen=True)
class SwarmParams:
    """Everything Algorithm 1 needs besides the world."""

    loop_rate_hz: float = 10.0
    loop_distance_m: float = 0.2
    neighbour_timeout_s: float = 1.0
    braking_mps2: float = math.inf
    """Deceleration the vehicle can brake with: the safety barriers act on the distance left
    after braking, not the distance now. ``inf`` (the ideal kinematic tracker) disables the
    look-ahead; for ``--fidelity multirotor`` the scenario loader sets it to half the MPC
    preset's horizontal acceleration limit (margin for the tracker's lag) unless the scenario
    gives one."""
    response_s: float = 0.0
    """How long the vehicle goes on at its speed before a new step slows it (its tracker's lag).
    With a finite ``braking_mps2`` a step closes on a neighbour by no more than the speed it
    can stop from, after this lag and braking at ``2 * braking_mps2`` (the preset's limit),
    within its half of the gap (``neighbour_forces.keep_clear``). For ``--fidelity
    multirotor`` the scenario loader sets 0.25 s unless the scenario gives one."""
    separation: SeparationParams = field(default_factory=SeparationParams)
    cohesion: CohesionParams = field(default_factory=CohesionParams)
    alignment: AlignmentParams = field(default_factory=AlignmentParams)
    navigation: NavigationParams = field(default_factory=NavigationParams)
    obstacle: ObstacleParams = field(default_factory=ObstacleParams)

    def __post_init__(self) -> None:
        positive("loop_rate_hz", self.loop_rate_hz)
        positive("loop_distance_m", self.loop_distance_m)
        positive("neighbour_timeout_s", self.neighbour_timeout_s)
        if not (isinstance(self.braking_mps2, int | float) and self.braking_mps2 > 0):
            raise ValueError(f"braking_mps2: must be > 0 (inf allowed), got {self.braking_mps2!r}")
        if not (math.isfinite(self.response_s) and self.response_s >= 0.0):
            raise ValueError(f"response_s: must be >= 0 and finite, got {self.response_s!r}")
        if self.loop_rate_hz > 1000:
            raise ValueError(f"loop_rate_hz: must be <= 1000, got {self.loop_rate_hz}")

    @property
    def loop_period_s(self) -> float:
        """Seconds per swarming loop (1 / ``loop_rate_hz``)."""
        return 1.0 / self.loop_rate_hz

    @property
    def response_loops(self) -> float:
        """``response_s`` in loops, as the clearance rule takes it."""
        return self.response_s * self.loop_rate_hz


@dataclass(frozen=True)
class OdometryParams:
    """Noise of each UAV's own odometry: Gauss–Markov position drift plus white velocity noise.

    Neighbours are localized as "their odometry minus mine", so drift appears as relative
    localization error (the thesis's "relative localization inaccuracy").
    """

    position_sigma_m: float = 0.05
    correlation_time_s: float = 10.0
    velocity_sigma_mps: float = 0.02

    def __post_init__(self) -> None:
        non_negative("position_sigma_m", self.position_sigma_m)
        positive("correlation_time_s", self.correlation_time_s)
        non_negative("velocity_sigma_mps", self.velocity_sigma_mps)
