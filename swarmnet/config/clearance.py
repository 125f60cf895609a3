"""The clearance a UAV keeps from its neighbours when the scenario does not set one.

``keep_clear`` holds a pair at ``swarm.separation.clearance_m`` *as the two UAVs see it*, from
their odometry, whose drift wanders slowly (Gauss–Markov, ``correlation_time_s`` 10 s). In a
crowd the navigation pull presses together, a held pair closes whenever its drift makes it look
farther apart and cannot step back when the drift swings, since each step away closes on
another held neighbour: its true distance ratchets down to the clearance less the largest
drift it has had. With 1.0 m, 0.35 m UAVs and 0.05 m of drift, ``nav_planar_5`` grown to 1000
UAVs ended with pairs 0.697 m apart, a collision (docs/design.md, "How far").

So the default is the two bodies plus ``CLEARANCE_SIGMAS`` standard deviations of a pair's
drift (``sqrt(2) * position_sigma_m`` along any line), never below ``SeparationParams``' own
1.0 m and never above ``SAFETY_SHARE`` of ``safety_distance_m`` (the clearance must lie below
the separation's steep term, which pushes a pair apart before the rule holds it; larger UAVs
or noisier odometry than that need the separation's distances scaled too). A value set in the
scenario or with ``--set`` is taken as given.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from swarmnet.core.params import OdometryParams, SeparationParams, SwarmParams

CLEARANCE_SIGMAS = 6.0
"""A pair's drift allowed for, in standard deviations: with 4.2 (1.0 m) the 1000-UAV crowd
above touched once a run (its closest pair had drifted 0.30 m); with 6 (1.124 m) its closest
pairs were 0.815 and 0.84 m on the same seeds."""


SAFETY_SHARE = 0.9
"""The default clearance is at most this share of ``safety_distance_m``."""


def default_clearance_m(
    uav_radius_m: float, odometry: OdometryParams, safety_distance_m: float
) -> float:
    """The bodies plus the drift's allowance, within [1.0 m, ``SAFETY_SHARE`` of
    ``safety_distance_m``] (module docstring)."""
    pair_sigma = math.sqrt(2.0) * odometry.position_sigma_m
    wanted = 2.0 * uav_radius_m + CLEARANCE_SIGMAS * pair_sigma
    return min(max(SeparationParams.clearance_m, wanted), SAFETY_SHARE * safety_distance_m)


def with_default_clearance(
    swarm: SwarmParams,
    swarm_table: Mapping[str, Any],
    uav_radius_m: float,
    odometry: OdometryParams,
) -> SwarmParams:
    """``swarm`` with ``default_clearance_m`` unless ``swarm.separation.clearance_m`` was set."""
    separation_table = swarm_table.get("separation", {})
    if "clearance_m" in separation_table:
        return swarm
    separation = swarm.separation
    clearance = default_clearance_m(uav_radius_m, odometry, separation.safety_distance_m)
    return dataclasses.replace(
        swarm, separation=dataclasses.replace(separation, clearance_m=clearance)
    )
