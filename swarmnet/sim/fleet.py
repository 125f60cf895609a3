"""Every UAV's vehicle at once: the kinematic tracker as arrays, multirotors as a batch.

``UavNode.step`` flies each UAV to the reference ``target - v - bias`` moving at ``v / dt``
(Algorithm 1's target in the odometry frame, the odometry's current error taken off); the
kinematic vehicle is exactly there after one loop. Here the same operations run over (N, 3)
arrays, which gives every float the scalar code gives. Multirotors (dynamics, SE(3)
controller, MPC) are flown together by ``MultirotorBatch``, which gives every UAV what its own
``MultirotorVehicle`` gives, fed the same tuples. With numba (``swarmnet.sim.compiled``) they
fly as ``CompiledFlight``: the physics steps of every UAV in one compiled call of the very
functions a UAV process runs. Without it: below ``BATCH_FROM_UAVS`` one by one, which costs
less there (numpy's per-call overhead on arrays this small), from there as one
``MultirotorBatch`` over numpy arrays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from swarmnet.scenario import Scenario

if TYPE_CHECKING:
    # The flight stack's batch and kernels are imported by a multirotor fleet only (a
    # kinematic swarm sim never needs them; MultirotorBatch only without the compiled kernel).
    from swarmnet.core.batch_flight import MultirotorBatch
    from swarmnet.core.flight import MultirotorVehicle
    from swarmnet.sim.flight_compiled import CompiledFlight

BATCH_FROM_UAVS = 16
"""Fewest multirotors flown as one ``MultirotorBatch`` (measured crossover: ~15 on one core)."""


class Fleet:
    """The N vehicles of a scenario, in ``uav_ids`` order."""

    def __init__(self, scenario: Scenario) -> None:
        self._dt = scenario.swarm.loop_period_s
        self.position = np.array(scenario.initial_positions, np.float64).reshape(-1, 3)
        """(N, 3) true positions, m."""
        self.velocity = np.zeros_like(self.position)
        """(N, 3) true velocities, m/s."""
        self._batch: MultirotorBatch | None = None
        self._compiled: CompiledFlight | None = None
        self._vehicles: list[MultirotorVehicle] | None = None
        if scenario.fidelity == "multirotor":
            from swarmnet.core.flight import seeded_vehicle
            from swarmnet.sim import flight_compiled
            from swarmnet.sim.compiled import warm
            from swarmnet.sim.flight_compiled import CompiledFlight

            # The UAV process's vehicles (node.make_vehicle) without the node and its agents.
            flown = [
                seeded_vehicle(scenario.flight, p, scenario.seed, uid)
                for uid, p in zip(scenario.uav_ids, scenario.initial_positions, strict=True)
            ]
            self._vehicles = flown
            fly = flight_compiled.kernel()
            if fly is not None:
                self._compiled = CompiledFlight(flown, fly)
                compiled = self._compiled
                compiled.warm_seconds = warm("multirotor flight", lambda: compiled.call(0))
            elif len(flown) >= BATCH_FROM_UAVS:
                from swarmnet.core.batch_flight import MultirotorBatch

                self._batch = MultirotorBatch(flown)
            self._read()

    def _read(self) -> None:
        if self._compiled is not None:
            self.position = self._compiled.position.copy()
            self.velocity = self._compiled.velocity.copy()
            return
        if self._batch is not None:
            self.position = np.ascontiguousarray(self._batch.position.T)
            self.velocity = np.ascontiguousarray(self._batch.state[0:3].T)
            return
        assert self._vehicles is not None
        self.position = np.array([v.position for v in self._vehicles], np.float64).reshape(-1, 3)
        self.velocity = np.array([v.velocity for v in self._vehicles], np.float64).reshape(-1, 3)

    def fly(self, target: np.ndarray, velocity: np.ndarray, bias: np.ndarray) -> None:
        """Fly one loop toward Algorithm 1's ``target`` (N, 3) at ``velocity`` (m/loop), both
        in the odometry frame whose error is ``bias``."""
        dt = self._dt
        rate = 1.0 / dt
        start = target - velocity - bias
        feed = velocity * rate
        if self._vehicles is None:
            # KinematicVehicle.advance: at the moving reference after one loop.
            q = start + feed * dt
            self.velocity = (q - self.position) / dt
            self.position = q
            return
        if self._compiled is not None:
            flight = self._compiled
            flight.fly_all(start, feed)
            flight.advance(dt)
            self._read()
            return
        batch = self._batch
        for i, (s, f) in enumerate(zip(start.tolist(), feed.tolist(), strict=True)):
            if batch is not None:
                batch.fly_to(i, (s[0], s[1], s[2]), velocity=(f[0], f[1], f[2]))
            else:
                vehicle = self._vehicles[i]
                vehicle.fly_to((s[0], s[1], s[2]), velocity=(f[0], f[1], f[2]))
                vehicle.advance(dt)
        if batch is not None:
            batch.advance(dt)
        self._read()
