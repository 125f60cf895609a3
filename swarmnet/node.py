"""One UAV as the swarm sees it: vehicle + odometry sensor + swarming agent, bus-agnostic.

The same ``UavNode`` runs inside ``swarm sim`` (all nodes in one loop over a MemoryBus) and
inside each ``swarm uav`` process (one node over Zenoh), which is what makes lockstep runs
reproduce the in-process trajectories. The node never touches the bus itself: its owner moves
frames between the node and the bus.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from swarmnet.core.agent import SwarmAgent
from swarmnet.core.column_agent import ColumnAgent
from swarmnet.core.flight import seeded_vehicle
from swarmnet.core.flocking import StepResult
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.odometry import OdometrySensor
from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.types import Odometry, Vec3
from swarmnet.core.vehicle import KinematicVehicle, Vehicle
from swarmnet.scenario import Scenario
from swarmnet.transport.messages import RxBatch, TxFrame


def make_vehicle(scenario: Scenario, uav_id: int, position: Vec3) -> Vehicle:
    """The vehicle ``scenario.fidelity`` asks for, seeded per UAV."""
    if scenario.fidelity == "multirotor":
        return seeded_vehicle(scenario.flight, position, scenario.seed, uav_id)
    return KinematicVehicle(position)


@dataclass
class UavNode:
    """One UAV as both runners fly it: vehicle, odometry sensor and swarming agent."""

    uav_id: int
    vehicle: Vehicle
    sensor: OdometrySensor
    agent: SwarmAgent
    loop_period_s: float
    odometry: Odometry | None = None
    """The odometry measured at the last broadcast (what the agent decides from)."""
    last_step: StepResult | None = None
    heard: set[int] = field(default_factory=set)
    """Neighbours whose new odometry arrived since ``take_heard`` was last called: who this
    UAV heard through the radio this loop (the radio graph of the recording)."""

    @classmethod
    def create(cls, scenario: Scenario, uav_id: int, field: ObstacleField) -> UavNode:
        """The node of UAV ``uav_id`` of ``scenario`` at its spawn position."""
        index = scenario.uav_ids.index(uav_id)
        position = scenario.initial_positions[index]
        dt = scenario.swarm.loop_period_s
        goal = scenario.goal.position if scenario.goal else None
        return cls(
            uav_id=uav_id,
            vehicle=make_vehicle(scenario, uav_id, position),
            sensor=OdometrySensor(uav_id, scenario.odometry, scenario.seed, dt),
            agent=SwarmAgent(uav_id, scenario.swarm, field, goal, scenario.altitude),
            loop_period_s=dt,
        )

    def broadcast(self, t: float) -> TxFrame:
        """Measure odometry at ``t`` and wrap it with the true position for the radio."""
        self.odometry = self.sensor.measure(t, self.vehicle.position, self.vehicle.velocity)
        return TxFrame(odometry=self.odometry, true_position=self.vehicle.position)

    def receive(self, batch: RxBatch, now: float) -> None:
        """Take in one radio batch of neighbour odometry that arrived at ``now``."""
        self.hear(batch.odometry, now)

    def hear(self, odometry: Iterable[Odometry], now: float) -> None:
        """Take in neighbours' odometry delivered by ``now``."""
        table = self.agent.table
        for odom in odometry:
            before = table.get(odom.uav_id)
            self.agent.hear(odom, now)
            if table.get(odom.uav_id) is not before:  # taken in: not a duplicate or older
                self.heard.add(odom.uav_id)

    def hear_late(self, entries: Iterable[tuple[Odometry, float]], now: float) -> None:
        """``hear`` for a realtime owner: each odometry with how much later than its radio
        delivery time it came, s (``swarmnet.core.staleness``)."""
        table = self.agent.table
        for odom, late_s in entries:
            before = table.get(odom.uav_id)
            self.agent.hear(odom, now, late_s)
            if table.get(odom.uav_id) is not before:
                self.heard.add(odom.uav_id)

    def hear_rows(self, rows: OdometryRows, now: float, late: np.ndarray) -> None:
        """``hear_late`` for a batch as columns (a ``ColumnAgent`` takes them as they are)."""
        agent = self.agent
        if isinstance(agent, ColumnAgent):
            self.heard.update(agent.hear_rows(rows, now, late).tolist())
        else:
            self.hear_late(zip(rows.odometry(), late.tolist(), strict=True), now)

    def take_heard(self) -> tuple[int, ...]:
        """Who was heard since the last call (sorted), and start over."""
        heard, self.heard = tuple(sorted(self.heard)), set()
        return heard

    def step(self, t: float) -> StepResult:
        """Algorithm 1 from the last odometry, then fly one loop toward its target.

        The target is in the odometry frame; the vehicle flies in the true one, so the
        odometry's current error is taken off (the tracker believes its odometry). The new
        velocity goes along as feed-forward: the reference starts where the UAV is and moves
        at ``v_new``, so it passes ``p_new`` one loop later, as Algorithm 1 means, and the MPC
        tracks a moving setpoint instead of planning to stop at every loop's target.
        """
        assert self.odometry is not None, "broadcast() before step()"
        result = self.agent.decide(self.odometry, t)
        bias = self.sensor.bias
        target = result.target
        rate = 1.0 / self.loop_period_s
        v = result.velocity
        # Start of the moving reference: p_new one loop earlier, i.e. where the UAV is.
        self.vehicle.fly_to(
            (target[0] - v[0] - bias[0], target[1] - v[1] - bias[1], target[2] - v[2] - bias[2]),
            velocity=(v[0] * rate, v[1] * rate, v[2] * rate),
        )
        self.vehicle.advance(self.loop_period_s)
        self.last_step = result
        return result
