"""Safe when overloaded: Algorithm 1's parameters adapted to data that came late.

An overloaded host (more UAV processes than its cores carry, a CPU hog) delivers odometry
late: a neighbour's process broadcasts after its loop time, the radio ticks late, the
receiver wakes late. The neighbour's position is still carried forward to my time at its
velocity (``SwarmAgent.neighbours``), but what it decided meanwhile is unknown, so its true
position may be off by up to the relative speed times the extra age. The rule here turns
that into two changes of the step's parameters, and into nothing at all on time:

- **lateness** of a table entry, ``late_s``: how much later than the radio's delivery time
  (``RxBatch.due``, stamp-based) the entry reached the agent. Only a realtime process
  measures it (``swarm uav``); ``swarm sim`` and lockstep deliver at the radio's time, so
  their lateness is 0 by construction, and so is every ``swarm sim`` trajectory's change;
- **excess age** ``e = max(0, late_s - dt)``: one loop of lateness is the normal wake-up and
  collection slack of a realtime loop and counts nothing; own **lag** (how far past its
  loop time this UAV's step starts) counts the same way, ``max(0, lag_s - dt)``;
- **margin** per neighbour ``m = min(2 * v_max * e, distance_m)`` with ``v_max`` the loop
  distance per second: both UAVs may have flown toward each other at full speed for ``e``.
  The step's separation ``distance_m`` and ``safety_distance_m`` grow by the largest margin
  of a neighbour within ``distance_m + m`` (a far stale neighbour widens nothing);
- **slow-down**: the loop distance is scaled by ``max(MIN_SPEED_SCALE, 1 / (1 + E / SLOW_S))``
  with ``E`` the largest excess age of those neighbours and of own lag, so with data a
  second too old a UAV flies at a third of its speed, and the error of everyone's carried-
  forward positions shrinks with it.

Pure: the owner passes the lateness with each entry and its own lag (``SwarmAgent.hear``,
``SwarmAgent.lag_s``; a realtime UAV's lag is the largest of its step's lateness, the radio's
silence beyond its heartbeat and the lateness of its latest deliveries,
``swarmnet.runtime.uav``). With no excess age anywhere the parameters are returned unchanged
(the same object), so the step is bit for bit the one without this module.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import replace

from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3

SLOW_S = 0.5
"""Excess age that halves the loop distance, s."""
MIN_SPEED_SCALE = 0.25
"""The loop distance is never scaled below this share (a UAV must still get out of the way)."""


def excess_age(late_s: float, loop_period_s: float) -> float:
    """The part of a lateness (or own lag) beyond one loop, s (0 at normal ages)."""
    return max(0.0, late_s - loop_period_s)


def margin_m(excess_s: float, params: SwarmParams) -> float:
    """How much farther to keep from a neighbour whose data is ``excess_s`` too old, m."""
    closing_mps = 2.0 * params.loop_distance_m * params.loop_rate_hz
    return min(closing_mps * excess_s, params.separation.distance_m)


def speed_scale(excess_s: float) -> float:
    """The share of the loop distance to fly with data (or own loops) ``excess_s`` late."""
    return max(MIN_SPEED_SCALE, 1.0 / (1.0 + excess_s / SLOW_S))


def adapt(
    params: SwarmParams,
    stale: Iterable[tuple[Vec3, float]],
    lag_s: float = 0.0,
) -> SwarmParams:
    """``params`` for one step, given the late neighbours (offset from me as the step sees
    it, m; lateness, s) and own lag, s.

    Returns ``params`` itself when nothing is late beyond one loop.
    """
    dt = params.loop_period_s
    d = params.separation.distance_m
    worst = excess_age(lag_s, dt)
    margin = 0.0
    for offset, late_s in stale:
        e = excess_age(late_s, dt)
        if e <= 0.0:
            continue
        m = margin_m(e, params)
        if math.hypot(offset[0], offset[1], offset[2]) < d + m:
            margin = max(margin, m)
            worst = max(worst, e)
    if worst <= 0.0:
        return params
    sep = params.separation
    return replace(
        params,
        loop_distance_m=params.loop_distance_m * speed_scale(worst),
        separation=replace(
            sep, distance_m=d + margin, safety_distance_m=sep.safety_distance_m + margin
        ),
    )
