"""What Algorithm 1 flies: anything with ``fly_to`` and ``advance``.

``KinematicVehicle`` is the ideal tracker of ``--fidelity kinematic``: it is at the commanded
target after one loop. ``--fidelity multirotor`` plugs ``swarmnet.core.flight.MultirotorVehicle``
(dynamics + SE(3) controller + MPC) into the same place.
"""

from __future__ import annotations

from typing import Protocol

from swarmnet.core.types import ZERO3, Vec3


class Vehicle(Protocol):
    """What a swarming agent flies: a position, a velocity, ``fly_to`` and ``advance``."""

    @property
    def position(self) -> Vec3:
        """True position, m."""

    @property
    def velocity(self) -> Vec3:
        """True velocity, m/s."""

    def fly_to(self, target: Vec3, velocity: Vec3 | None = None) -> None:
        """New position reference (world frame).

        With ``velocity`` (m/s) the reference moves: ``target + velocity * tau`` from now.
        """

    def advance(self, duration: float) -> None:
        """Fly for ``duration`` seconds of simulated time."""


class KinematicVehicle:
    """Reaches the commanded target exactly at the end of each ``advance``."""

    def __init__(self, position: Vec3) -> None:
        self._position = position
        self._velocity = ZERO3
        self._target = position
        self._pending_velocity: Vec3 | None = None

    @property
    def position(self) -> Vec3:
        """True position, m."""
        return self._position

    @property
    def velocity(self) -> Vec3:
        """True velocity, m/s."""
        return self._velocity

    def fly_to(self, target: Vec3, velocity: Vec3 | None = None) -> None:
        # The ideal tracker is where the reference is after one loop.
        """Aim for ``target`` (with ``velocity`` as the velocity to fly)."""
        self._target = target
        self._pending_velocity = velocity

    def advance(self, duration: float) -> None:
        """Move for ``dt`` seconds (ideal tracker: exactly to the target)."""
        p, q = self._position, self._target
        v = self._pending_velocity
        if v is not None:
            q = (q[0] + v[0] * duration, q[1] + v[1] * duration, q[2] + v[2] * duration)
        self._velocity = (
            (q[0] - p[0]) / duration,
            (q[1] - p[1]) / duration,
            (q[2] - p[2]) / duration,
        )
        self._position = q
