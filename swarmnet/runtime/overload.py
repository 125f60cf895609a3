"""A realtime UAV on an overloaded host: its reach guard, and loops it is too late to fly.

Two things a ``swarm uav`` process needs only in realtime, kept out of its loop module:

- ``reach_guard_for``: the scenario's ``swarmnet.core.reach_guard`` (every UAV's spawn point,
  the swarm's top speed, the clearance from the UAVs' size and odometry error);
- ``ThawWatch``: whether the process was stopped (SIGSTOP, a ``stop`` fault, Ctrl-Z) since the
  last look. A UAV more than ``MAX_BEHIND_LOOPS`` behind skips ahead; whether those loops have
  truths depends on *why* it is behind. An overloaded process was alive all along, waiting for
  a core: its vehicle (whose physics is this process) is held where it was for the skipped
  loops and their truths say so, so the run has every sample. A stopped process flew nothing
  while stopped; the kernel tells it so on resumption (SIGCONT, which only a stopped process
  is sent by the fault tool), and its skipped loops stay a gap that its fault excuses
  (``swarmnet.runtime.verdict``). A process frozen without a signal (a cgroup freezer, ``docker
  pause``) is not told, and is taken for an overloaded one.
"""

from __future__ import annotations

import math
import signal
from collections.abc import Iterator
from types import FrameType

from swarmnet.core.reach_guard import GuardParams, ReachGuard
from swarmnet.core.types import ZERO3
from swarmnet.node import UavNode
from swarmnet.scenario import Scenario

SPEED_SLACK = 1.25
"""Top speed over the loop distance per loop: tracking overshoot and the odometry drift's
share of each commanded step."""
ODOMETRY_SIGMAS = 4.0
"""Odometry error of a pair allowed for in the clearance, in standard deviations of the
difference of two UAVs' position errors (each ``position_sigma_m`` per axis)."""


def guard_params(scenario: Scenario) -> GuardParams:
    """The reach guard's parameters of ``scenario``'s swarm."""
    swarm = scenario.swarm
    pair_sigma = math.sqrt(2.0) * scenario.odometry.position_sigma_m
    return GuardParams(
        speed_mps=SPEED_SLACK * swarm.loop_distance_m * swarm.loop_rate_hz,
        clearance_m=2.0 * scenario.uav_radius_m + ODOMETRY_SIGMAS * pair_sigma,
    )


def reach_guard_for(scenario: Scenario, uav_id: int) -> ReachGuard:
    """UAV ``uav_id``'s guard, knowing every UAV of ``scenario`` at its spawn point."""
    roster = dict(zip(scenario.uav_ids, scenario.initial_positions, strict=True))
    return ReachGuard(uav_id, roster, guard_params(scenario))


class ThawWatch:
    """Notes SIGCONT: the process was stopped and has just been resumed."""

    def __init__(self) -> None:
        self._thawed = False
        self.thaws = 0

    def install(self) -> None:
        """Handle SIGCONT (main thread only, as every Python signal handler)."""

        def on_continue(_signum: int, _frame: FrameType | None) -> None:
            self._thawed = True
            self.thaws += 1

        signal.signal(signal.SIGCONT, on_continue)

    def take(self) -> bool:
        """Whether the process was resumed since the last call."""
        thawed, self._thawed = self._thawed, False
        return thawed


def held_loops(node: UavNode, first: int, count: int) -> Iterator[int]:
    """Fly ``node``'s vehicle through loops ``first`` .. ``first + count - 1``, which the process
    had no time to decide, holding where it is; yields each loop once its vehicle has flown it.

    The physics goes on (a multirotor brakes to the hold), and no step is decided on data the
    process could not take in: a hold is what the reach guard of the others allows for.
    """
    vehicle = node.vehicle
    vehicle.fly_to(vehicle.position, velocity=ZERO3)
    for k in range(first, first + count):
        vehicle.advance(node.loop_period_s)
        yield k
