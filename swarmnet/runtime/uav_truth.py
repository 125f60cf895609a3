"""What a UAV process reports about itself besides its frames: the truth of a loop, the probe.

``truth_state`` builds the ``TruthState`` a realtime or lockstep UAV publishes after each loop
(for the recorder, the launcher and the dashboard): where the vehicle truly is, what its table
holds, how near the nearest neighbour and obstacle are. ``write_probe`` writes the measurement
log of ``swarm uav --probe-log`` (every odometry delivered, ``PROBE_COLUMNS``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from swarmnet.core.column_agent import ColumnAgent
from swarmnet.core.geometry import ObstacleField
from swarmnet.node import UavNode
from swarmnet.transport.messages import TruthState

PROBE_COLUMNS = ("sender", "seq", "stamp", "batch_seq", "due", "received", "delivered")
"""``due``: the delivery time the radio decided (``received`` for a batch delivered on
arrival); ``received``: the batch reached the Zenoh handler; ``delivered``: handed to the node's
inbox of odometry (the held entry was released)."""

ProbeRow = tuple[int, int, float, int, float, float, float]


def truth_state(
    node: UavNode, obstacles: ObstacleField, k: int, dt: float, health: str
) -> TruthState:
    """The true state of ``node`` after loop ``k`` (loop period ``dt``), with ``health``."""
    own = node.odometry
    assert own is not None
    agent = node.agent
    nearest_nb: float | None = None
    newest = -math.inf
    if isinstance(agent, ColumnAgent):
        rows = agent.rows
        count, ids = len(rows), tuple(rows.ids.tolist())
        if count:
            off = rows.position - np.asarray(own.position, np.float64)
            ox, oy, oz = off[:, 0], off[:, 1], off[:, 2]
            nearest_nb = float(np.sqrt(ox * ox + oy * oy + oz * oz).min())  # as math.sqrt
            newest = float(rows.stamp.max())
    else:
        table = agent.table
        count, ids = len(table), tuple(sorted(table))
        for o in table.values():
            dx = o.position[0] - own.position[0]
            dy = o.position[1] - own.position[1]
            dz = o.position[2] - own.position[2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            nearest_nb = d if nearest_nb is None else min(nearest_nb, d)
            newest = max(newest, o.stamp)
    position = node.vehicle.position
    nearest_ob = max(0.0, obstacles.nearest_distance(position)) if len(obstacles) else None
    return TruthState(
        node.uav_id,
        k,
        (k + 1) * dt,
        position,
        node.vehicle.velocity,
        neighbours=count,
        nearest_neighbour_m=nearest_nb,
        nearest_obstacle_m=nearest_ob,
        neighbour_age_s=max(0.0, k * dt - newest) if count else None,
        health=health,
        odom_position=own.position,
        neighbour_ids=ids,
        heard_ids=node.take_heard(),
    )


def write_probe(path: Path, rows: Iterable[ProbeRow]) -> None:
    """The probe log: ``PROBE_COLUMNS``, then one row per odometry delivered."""
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(PROBE_COLUMNS)
        writer.writerows(rows)
