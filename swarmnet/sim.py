"""``swarm sim``: every UAV of a scenario stepped by one loop, over an in-memory bus.

Each loop k at t = k * dt runs the phases a lockstep multi-process run also runs:

1. every UAV measures its odometry and broadcasts a ``TxFrame`` (bus -> radio relay);
2. the radio relay decides every (sender, receiver) pair and delivers due ``RxBatch``es,
   handed to the receiving nodes as objects (``RadioRelay.hand_over``: the bytes would say
   the same, and skipping them saves a fifth of the run);
3. every UAV runs Algorithm 1 on what it has heard and flies one loop.

The true state after phase 3 is recorded. Nothing here reads a clock: the run is a pure
function of the scenario (and its seed).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swarmnet.core import metrics as m
from swarmnet.core.geometry import ObstacleField
from swarmnet.node import UavNode
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.relay import RadioRelay
from swarmnet.radio.schedule import RadioEvent, ScheduleCursor, apply_event
from swarmnet.record import RunRecorder, UavSample
from swarmnet.scenario import Scenario
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch

Progress = Callable[[int, int], None]
"""Called as ``progress(loops_done, loops_total)``."""

RUN_ID = "sim"
OBSTACLE_RANGE_M = 10.0
"""Obstacle distances are tracked up to this far; beyond, a UAV counts as clear (inf)."""


@dataclass
class SimResult:
    """Everything a run produced: arrays for analysis, metrics for ``metrics.json``."""

    scenario: Scenario
    trajectory: m.Trajectory
    t: np.ndarray
    metrics: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)

    @property
    def positions(self) -> np.ndarray:
        return self.trajectory.positions

    @property
    def failed_safety(self) -> bool:
        return bool(self.metrics["collisions"] or self.metrics["obstacle_penetrations"])


def simulate(
    scenario: Scenario,
    *,
    recorder: RunRecorder | None = None,
    progress: Progress | None = None,
) -> SimResult:
    """Run ``scenario`` in this process and return its trajectory and metrics."""
    field_ = ObstacleField(scenario.obstacles)
    bus = MemoryBus()
    channel = RadioChannel(scenario.radio, scenario.seed)
    events: list[dict[str, Any]] = []

    def radio_event(t: float, event: RadioEvent, error: str | None, _source: str) -> None:
        detail = event.describe() + ("" if error is None else f" refused: {error}")
        events.append(_event(t, "radio", None, detail))

    nodes = [UavNode.create(scenario, uid, field_) for uid in scenario.uav_ids]
    by_id = {node.uav_id: node for node in nodes}
    now = [0.0]

    def hand_over(batch: RxBatch) -> None:
        by_id[batch.receiver].receive(batch, now[0])

    relay = RadioRelay(
        bus, channel, RUN_ID, schedule=scenario.schedule, on_event=radio_event, hand_over=hand_over
    )
    relay.start()

    n, loops, dt = len(nodes), scenario.loops, scenario.swarm.loop_period_s
    positions = np.empty((loops, n, 3))
    velocities = np.empty((loops, n, 3))
    obstacle_distance = np.full((loops, n), math.inf)
    neighbour_counts = np.zeros((loops, n), dtype=np.int32)
    penetrating: set[tuple[int, int]] = set()
    collided: set[tuple[int, int]] = set()
    for k in range(loops):
        t = k * dt
        now[0] = t
        for node in nodes:
            frame = node.broadcast(t)
            bus.put(keys.tx_odom(RUN_ID, node.uav_id), codec.encode(frame))
        relay.tick(t)
        for node in nodes:
            node.step(t)
        t_end = (k + 1) * dt
        for i, node in enumerate(nodes):
            positions[k, i] = node.vehicle.position
            velocities[k, i] = node.vehicle.velocity
            neighbour_counts[k, i] = len(node.agent.table)
        if len(field_):
            for i in range(n):
                p = nodes[i].vehicle.position
                obstacle_distance[k, i] = d = field_.nearest_distance(p, OBSTACLE_RANGE_M)
                if d < scenario.uav_radius_m:
                    for hit in field_.within(p, scenario.uav_radius_m):
                        if (i, hit.index) not in penetrating:
                            penetrating.add((i, hit.index))
                            events.append(
                                _event(
                                    t_end, "penetration", nodes[i].uav_id, f"obstacle {hit.index}"
                                )
                            )
        for i, j in m.close_pairs(positions[k], 2 * scenario.uav_radius_m):
            if (i, j) not in collided:
                collided.add((i, j))
                events.append(
                    _event(t_end, "collision", nodes[i].uav_id, f"with UAV {nodes[j].uav_id}")
                )
        for node in nodes:
            for e in node.agent.events:
                events.append(_event(e.t, e.kind, e.uav_id, f"neighbour {e.neighbour_id}"))
            node.agent.events.clear()
        if recorder is not None:
            _record(recorder, k, t_end, nodes, events)
        if progress is not None:
            progress(k + 1, loops)
    relay.close()
    bus.close()

    reach = reach_graphs(scenario, positions)
    trajectory = m.Trajectory(positions, velocities, obstacle_distance, reach, neighbour_counts)
    result_metrics = compute_metrics(scenario, trajectory, len(penetrating))
    result_metrics["radio"] = radio_counters(channel, relay.rejects.total)
    return SimResult(scenario, trajectory, t_axis(scenario), result_metrics, events)


def t_axis(scenario: Scenario) -> np.ndarray:
    """Time of each recorded state: the end of loop k, (k + 1) * dt."""
    return np.arange(1, scenario.loops + 1) * scenario.swarm.loop_period_s


def reach_graphs(
    scenario: Scenario, positions: np.ndarray, channel: RadioChannel | None = None
) -> np.ndarray:
    """(T, N, N) radio-reach graph of every loop from true positions (NaN: not reachable).

    The scenario's radio schedule is replayed on a fresh channel (``channel`` is used only
    for a scenario without a schedule), so loop k's graph reflects the partitions, blackouts
    and parameters in force at loop k (events with ``t_s <= k * dt``): what the relay applied
    to that loop's frames.
    """
    if channel is None or scenario.schedule:
        channel = RadioChannel(scenario.radio, scenario.seed)
    cursor = ScheduleCursor(scenario.schedule)
    dt = scenario.swarm.loop_period_s
    loops, n = positions.shape[:2]
    reach = np.zeros((loops, n, n), dtype=bool)
    ids = scenario.uav_ids
    for k in range(loops):
        if cursor.pending:
            for event in cursor.due(k * dt):
                # An event the relay refused is refused here too, and changes nothing.
                with contextlib.suppress(ValueError):
                    apply_event(channel, event)
        rows = [tuple(p) for p in positions[k].tolist()]
        for i in range(n):
            for j in range(i + 1, n):
                if math.isnan(rows[i][0]) or math.isnan(rows[j][0]):
                    continue
                linked = channel.reach(rows[i], rows[j], ids[i], ids[j])
                reach[k, i, j] = reach[k, j, i] = linked
    return reach


def radio_counters(channel: RadioChannel, rejected: int) -> dict[str, int]:
    counters = dict(sorted(channel.counters.items()))
    counters["rejected"] = rejected
    return counters


def _event(t: float, kind: str, uav_id: int | None, detail: str) -> dict[str, Any]:
    return {"t": t, "kind": kind, "uav_id": uav_id, "detail": detail}


def _record(
    recorder: RunRecorder, k: int, t: float, nodes: list[UavNode], events: list[dict[str, Any]]
) -> None:
    samples = []
    for node in nodes:
        odom = node.odometry
        assert odom is not None
        samples.append(
            UavSample(node.uav_id, node.vehicle.position, node.vehicle.velocity, odom.position)
        )
    neighbours = {node.uav_id: tuple(sorted(node.agent.table)) for node in nodes}
    recorder.loop(k, t, samples, neighbours)
    for e in events:
        if not e.get("recorded"):
            recorder.event(e["t"], e["kind"], e["uav_id"], e["detail"])
            e["recorded"] = True


def compute_metrics(
    scenario: Scenario, trajectory: m.Trajectory, penetrating_pairs: int
) -> dict[str, Any]:
    """The ``metrics.json`` of DESIGN §6 from true states (``radio``/``timing`` set by caller)."""
    positions, velocities = trajectory.positions, trajectory.velocities
    min_pair, n_collisions = m.collisions(positions, scenario.uav_radius_m)
    finite = trajectory.obstacle_distance[np.isfinite(trajectory.obstacle_distance)]
    start = tuple(np.mean(scenario.initial_positions, axis=0))
    goal = scenario.goal.position if scenario.goal else None
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "uavs": len(scenario.uav_ids),
        "fidelity": scenario.fidelity,
        "clock": "sim",
        "duration_s": scenario.duration_s,
        "loops": scenario.loops,
        "min_pair_distance_m": min_pair,
        "collisions": n_collisions,
        "min_obstacle_distance_m": float(finite.min()) if finite.size else None,
        "obstacle_penetrations": penetrating_pairs,
        "lattice": m.lattice_stats(positions, scenario.swarm.separation.distance_m),
        "goal": (
            m.goal_metrics(positions, scenario.goal.position, scenario.goal.tolerance_m)
            if scenario.goal
            else None
        ),
        **m.swarm_metrics(trajectory),
        "side_split": m.side_split(
            positions,
            scenario.obstacles,
            (start[0], start[1], start[2]),
            goal,
            scenario.swarm.separation.distance_m,
        ),
        "mean_speed_mps": float(np.linalg.norm(velocities[-1], axis=1).mean()),
        "trajectory_sha256": m.trajectory_sha256(positions, velocities),
        "radio": None,
        "timing": None,
    }
    return out
