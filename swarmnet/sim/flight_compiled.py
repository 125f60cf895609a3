"""Multirotors flown by the compiled twin of ``fly_steps``: what ``swarm sim`` flies.

Each loop: every vehicle's ``fly_to`` and, when due, the MPC solves of every UAV's own
``MpcTracker`` at once (``swarmnet.core.mpc_batch``; OSQP stays per UAV and axis), then one
compiled call flies every UAV's physics steps (``swarmnet.sim.fleet_kernel.fly_fleet`` over
``swarmnet.core.flight_kernel.fly_steps``, the function each UAV process runs interpreted).
The state lives in arrays between loops; the trackers get their reference state before a
solve and give their plans back after it. The vehicles' bodies and controllers are read once
at the start and then left behind.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from swarmnet.core import flight_kernel as fk
from swarmnet.core import mpc_batch
from swarmnet.core.flight import MultirotorVehicle
from swarmnet.errors import NumericalError
from swarmnet.sim import compiled
from swarmnet.sim import fleet_kernel as flk

FAMILY = (
    fk.forcing, fk.deriv, fk.rotor_step, fk.state_sum, fk.extremes, fk.mix, fk.control,
    fk.rotation, fk.clipped_jerk, fk.propagate_axis, fk.fly_steps,
    flk.body_row, flk.ref_row, flk.fly_fleet,
)  # fmt: skip
"""The functions compiled together (``fly_fleet`` and everything it calls)."""


def kernel() -> Callable[..., Any] | None:
    """The compiled ``fly_fleet`` (made once per process), or None when compiling is off."""
    twins = compiled.twins_once(FAMILY)
    return None if twins is None else twins["fly_fleet"]


def compile_pending() -> bool:
    """Whether making the kernel will compile it (seconds) rather than load it: compiling is
    on and this machine's cache has no code for the current sources."""
    return (
        compiled.enabled()
        and not compiled.made(FAMILY)
        and not compiled.is_cached(FAMILY, "fly_fleet")
    )


class CompiledFlight:
    """Flies the given vehicles (equal ``FlightParams``, not yet advanced) from now on, with
    ``fly`` (``fly_fleet``, compiled or not)."""

    def __init__(self, vehicles: Sequence[MultirotorVehicle], fly: Callable[..., Any]) -> None:
        if not vehicles:
            raise ValueError("vehicles: need at least one")
        first = vehicles[0]
        for v in vehicles:
            if v.params != first.params or v.steps != 0:
                raise ValueError("vehicles: must share FlightParams and not have flown yet")
        self._fly = fly
        self._vehicles = list(vehicles)
        self._trackers = [v.mpc for v in vehicles]
        self.dt = first.dt
        self._rate = first.params.physics_rate_hz
        self._per_mpc = round(first.params.physics_rate_hz / first.params.mpc_rate_hz)
        self._kicks = first.body._gust_kick > 0.0
        self.constants = first.constants
        self.steps = 0
        state = [v.kernel_inputs(0) for v in vehicles]  # no draws for 0 steps
        self.bodies = np.array([s[0] for s in state], np.float64)
        self.gusts = np.array([s[1] for s in state], np.float64)
        self.integrals = np.array([s[3] for s in state], np.float64)
        self.thrusts = np.array([v.controller.last_thrust for v in vehicles], np.float64)
        self.refs = np.array([s[4] for s in state], np.float64)
        self.clocks = np.array([s[5] for s in state], np.float64)
        self.plans = np.array([s[6] for s in state], np.float64)
        self.done = np.zeros(len(vehicles), np.int64)
        self.warm_seconds = 0.0
        """Seconds the first (compiling or cache-loading) call took."""

    def fly_to(self, index: int, target: tuple[float, float, float],
               velocity: tuple[float, float, float]) -> None:  # fmt: skip
        """``MultirotorVehicle.fly_to`` of the ``index``-th vehicle."""
        self._vehicles[index].fly_to(target, velocity)
        self.clocks[index, 1] = 0.0  # the command's age

    def fly_all(self, targets: np.ndarray, velocities: np.ndarray) -> None:
        """``fly_to`` of every vehicle in order, targets and velocities (N, 3) as arrays."""
        if not (np.isfinite(targets).all() and np.isfinite(velocities).all()):
            for i, (s, f) in enumerate(zip(targets.tolist(), velocities.tolist(), strict=True)):
                self.fly_to(i, (s[0], s[1], s[2]), (f[0], f[1], f[2]))  # raises where it must
            return
        # MultirotorVehicle.fly_to less its finiteness check, done above for all: the goals
        # are the same Python floats.
        for tracker, s, f in zip(self._trackers, targets.tolist(), velocities.tolist(),
                                 strict=True):  # fmt: skip
            tracker.set_goal((s[0], s[1], s[2]), (f[0], f[1], f[2]))
        self.clocks[:, 1] = 0.0  # the commands' age

    def _solve(self) -> None:
        refs, clocks = self.refs.tolist(), self.clocks.tolist()
        trackers = self._trackers
        for i, tracker in enumerate(trackers):
            tracker.set_kernel_state(refs[i], clocks[i][0], clocks[i][1])
        # All trackers' solves at once (the same plans bit for bit, mpc_batch); one by one
        # when a tracker is not the plain one (a test's failing planner).
        if mpc_batch.batchable(trackers):
            solved = mpc_batch.solve_all(trackers, out=self.plans)
        else:
            solved = [tracker.solve() for tracker in trackers]
            for i, ok in enumerate(solved):
                if ok:
                    self.plans[i] = trackers[i].plans
        self.clocks[np.array(solved, bool), 0] = 0.0

    def call(self, steps: int) -> None:
        """``steps`` physics steps of every UAV with no solve among them (``fly_fleet``)."""
        draws = np.empty((len(self._vehicles), 0))
        if self._kicks and steps:
            draws = np.array([v.body.gust_draws(steps) for v in self._vehicles], np.float64)
        self._fly(
            steps, self.bodies, self.gusts, draws, self.integrals, self.thrusts, self.refs,
            self.clocks, self.plans, self.done, *self.constants,
        )  # fmt: skip

    def advance(self, duration: float) -> None:
        """Simulate ``duration`` seconds, a whole number of physics steps, for every UAV."""
        n = round(duration * self._rate)
        if not (np.isfinite(duration) and duration >= 0.0) or abs(n * self.dt - duration) > 1e-9:
            raise ValueError(
                f"duration: must be a non-negative multiple of {self.dt} s, got {duration}"
            )
        while n:
            if self.steps % self._per_mpc == 0:
                self._solve()
            chunk = min(n, self._per_mpc - self.steps % self._per_mpc)
            self.call(chunk)
            short = np.flatnonzero(self.done != chunk)
            finite = np.isfinite(self.bodies[:, :13]).all(axis=1)
            if short.size or not finite.all():
                bad = int(short[0]) if short.size else int(np.flatnonzero(~finite)[0])
                raise NumericalError(
                    f"multirotor state became non-finite at t={self.clocks[bad, 2]:.3f} s "
                    f"(UAV #{bad} of the batch)"
                )
            self.steps += chunk
            n -= chunk

    @property
    def position(self) -> np.ndarray:
        """(N, 3) true positions, m."""
        return self.bodies[:, 0:3]

    @property
    def velocity(self) -> np.ndarray:
        """(N, 3) true velocities, m/s."""
        return self.bodies[:, 3:6]
