"""N ``MultirotorVehicle`` flight stacks stepped together: what ``swarm sim`` flies.

``MultirotorVehicle.advance`` runs, every physics step, the MPC solve when due, the SE(3)
controller, one RK4 step and the reference propagation, in Python floats for one UAV (a UAV
process flies exactly that). Here the controller, the dynamics and the propagation run over
arrays for all UAVs at once (``BatchController``, ``BatchDynamics``), with the same
floating-point operations in the same order, so every UAV's trajectory is the one its own
``MultirotorVehicle`` gives, bit for bit (``tests/property/test_batch_flight.py``, and the
engines test compares the simulator with the per-UAV reference engine on every world).

The MPC stays per UAV: each vehicle's own ``MpcTracker`` plans on its schedule (10 Hz), with
the reference state, plan age and command age handed to it before and its plan read back
after; between solves the plan is a constant jerk per segment, gathered for all UAVs.
A non-finite state raises ``NumericalError`` at the end of the ``advance`` that produced it
(the scalar vehicle raises at the step itself); either way the run stops there.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmnet.core import mpc_batch
from swarmnet.core.batch_control import BatchController
from swarmnet.core.batch_dynamics import BatchDynamics
from swarmnet.core.flight import MultirotorVehicle
from swarmnet.core.types import Vec3
from swarmnet.errors import NumericalError


class MultirotorBatch:
    """Flies the given vehicles (equal ``FlightParams``, not yet advanced) from now on.

    The vehicles' MPC trackers and random generators are used; their bodies and controllers
    are read once here and then left behind (read positions and velocities from the batch).
    """

    def __init__(self, vehicles: Sequence[MultirotorVehicle]) -> None:
        if not vehicles:
            raise ValueError("vehicles: need at least one")
        params = vehicles[0].params
        for v in vehicles:
            if v.params != params or v.steps != 0:
                raise ValueError("vehicles: must share FlightParams and not have flown yet")
        self.params = params
        self._vehicles = list(vehicles)
        self._trackers = [v.mpc for v in vehicles]
        self._rngs = [v.body._rng for v in vehicles]  # the gusts' own seeded streams
        self.dt = vehicles[0].dt
        self._steps_per_mpc = round(params.physics_rate_hz / params.mpc_rate_hz)
        self.steps = 0
        self._dynamics = BatchDynamics(params.multirotor, params.wind, self.dt)
        self._controller = BatchController(params.control, params.multirotor, params.yaw)
        bodies = [v.body for v in vehicles]
        self.position = np.array([[b.px, b.py, b.pz] for b in bodies]).T.copy()
        """(3, N) true positions, m."""
        self.state = np.array(
            [[b.vx, b.vy, b.vz, b.qw, b.qx, b.qy, b.qz, b.wx, b.wy, b.wz] for b in bodies]
        ).T.copy()
        """(10, N) velocity, quaternion (w, x, y, z) and body rates."""
        self.motors = np.array([b.motors for b in bodies]).T.copy()
        self.gust = np.array([b.gust for b in bodies]).T.copy()
        self.integral = np.array([v.controller.integral for v in vehicles]).T.copy()
        self.thrust = np.array([v.controller.last_thrust for v in vehicles])
        n = len(vehicles)
        mpc = params.mpc
        self._horizon, self._segment = mpc.horizon_steps, mpc.step_s
        # Reference (position, velocity, acceleration) per axis, (3, N) each.
        ref = np.array([t._state for t in self._trackers])  # (N, axis, 3)
        self._ref = [ref[:, :, k].T.copy() for k in range(3)]
        self._plans = np.array([t._plans for t in self._trackers]).transpose(1, 0, 2).copy()
        self._plan_age = np.array([t._plan_age for t in self._trackers])
        self._command_age = np.array([t._command_age for t in self._trackers])
        lim = self._trackers[0].limits
        self._v_max = np.array([[a.v_max] for a in lim])
        self._a_max = np.array([[a.a_max] for a in lim])
        self._j_max = np.array([[a.j_max] for a in lim])
        self._uavs = np.arange(n)

    def __len__(self) -> int:
        return len(self._vehicles)

    def fly_to(self, index: int, target: Vec3, velocity: Vec3 | None = None) -> None:
        """``MultirotorVehicle.fly_to`` of the ``index``-th vehicle."""
        self._vehicles[index].fly_to(target, velocity)
        self._command_age[index] = 0.0

    def _solve(self) -> None:
        """Every tracker plans from the reference state of the arrays (its schedule is ours)."""
        p, v, a = (r.tolist() for r in self._ref)
        plan_age, command_age = self._plan_age.tolist(), self._command_age.tolist()
        trackers = self._trackers
        for i, tracker in enumerate(trackers):
            tracker._state = [[p[k][i], v[k][i], a[k][i]] for k in range(3)]
            tracker._plan_age, tracker._command_age = plan_age[i], command_age[i]
        # All at once when they are plain trackers (the same plans bit for bit, mpc_batch).
        if mpc_batch.batchable(trackers):
            solved = mpc_batch.solve_all(trackers)
        else:
            solved = [tracker.solve() for tracker in trackers]
        for i, ok in enumerate(solved):
            if ok:
                self._plans[:, i, :] = trackers[i]._plans
                self._plan_age[i] = 0.0

    def _jerk(self) -> np.ndarray:
        """(3, N) clipped jerk of every UAV's current plan segment (``MpcTracker._jerk``)."""
        index = ((self._plan_age + 1e-9) / self._segment).astype(np.intp)
        past = index >= self._horizon
        jerk = self._plans[:, self._uavs, np.minimum(index, self._horizon - 1)]
        if past.any():
            _, v, a = self._ref
            jerk = np.where(past, -4.0 * a - 4.0 * v, jerk)  # the braking law
        return np.minimum(np.maximum(jerk, -self._j_max), self._j_max)

    def advance(self, duration: float) -> None:
        """Simulate ``duration`` seconds, a whole number of physics steps, for every UAV."""
        n = round(duration * self.params.physics_rate_hz)
        if not (np.isfinite(duration) and duration >= 0.0) or abs(n * self.dt - duration) > 1e-9:
            raise ValueError(
                f"duration: must be a non-negative multiple of {self.dt} s, got {duration}"
            )
        dt, dyn, ctrl = self.dt, self._dynamics, self._controller
        dt2, dt3 = dt * dt / 2.0, dt * dt * dt / 6.0
        kick = dyn.gust_kick
        for _ in range(n):
            if self.steps % self._steps_per_mpc == 0:
                self._solve()
            jerk = self._jerk()
            p, v, a = self._ref
            commands, self.integral, self.thrust = ctrl.update(
                self.position, self.state, self.integral, (p, v, a, jerk), dt
            )
            wind = dyn.steady + self.gust
            self.position, self.state, self.motors = dyn.step(
                self.position, self.state, self.motors, commands, wind
            )
            if kick > 0.0:
                draws = np.array([[r.gauss(), r.gauss(), r.gauss()] for r in self._rngs]).T
                self.gust = dyn.gust_phi * self.gust + kick * draws
            # MpcTracker.propagate: exact for a constant jerk, then clipped to the limits.
            self._plan_age = self._plan_age + dt
            self._command_age = self._command_age + dt
            new_p = ((p + v * dt) + a * dt2) + jerk * dt3
            new_v = np.minimum(np.maximum((v + a * dt) + jerk * dt2, -self._v_max), self._v_max)
            new_a = np.minimum(np.maximum(a + jerk * dt, -self._a_max), self._a_max)
            self._ref = [new_p, new_v, new_a]
            self.steps += 1
        if not np.isfinite(self.position.sum() + self.state.sum()):
            finite = np.isfinite(np.concatenate((self.position, self.state))).all(axis=0)
            bad = int(np.flatnonzero(~finite)[0])
            raise NumericalError(
                f"multirotor state became non-finite at t={self.steps * dt:.3f} s "
                f"(UAV #{bad} of the batch)"
            )

    def positions(self) -> list[Vec3]:
        """Every UAV's true position, m."""
        return [(x, y, z) for x, y, z in self.position.T.tolist()]
