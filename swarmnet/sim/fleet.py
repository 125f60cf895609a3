"""Every UAV's vehicle at once: the kinematic tracker as arrays, multirotors one by one.

``UavNode.step`` flies each UAV to the reference ``target - v - bias`` moving at ``v / dt``
(Algorithm 1's target in the odometry frame, the odometry's current error taken off); the
kinematic vehicle is exactly there after one loop. Here the same operations run over (N, 3)
arrays, which gives every float the scalar code gives. A multirotor (dynamics, SE(3)
controller, MPC) keeps its own ``MultirotorVehicle`` per UAV, fed the same tuples.
"""

from __future__ import annotations

import numpy as np

from swarmnet.node import make_vehicle
from swarmnet.scenario import Scenario


class Fleet:
    """The N vehicles of a scenario, in ``uav_ids`` order."""

    def __init__(self, scenario: Scenario) -> None:
        self._dt = scenario.swarm.loop_period_s
        self.position = np.array(scenario.initial_positions, np.float64).reshape(-1, 3)
        """(N, 3) true positions, m."""
        self.velocity = np.zeros_like(self.position)
        """(N, 3) true velocities, m/s."""
        self._vehicles = None
        if scenario.fidelity == "multirotor":
            self._vehicles = [
                make_vehicle(scenario, uid, p)
                for uid, p in zip(scenario.uav_ids, scenario.initial_positions, strict=True)
            ]
            self._read()

    def _read(self) -> None:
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
        for vehicle, s, f in zip(self._vehicles, start.tolist(), feed.tolist(), strict=True):
            vehicle.fly_to((s[0], s[1], s[2]), velocity=(f[0], f[1], f[2]))
            vehicle.advance(dt)
        self._read()
