"""The batch engine of ``swarm sim``: the whole swarm's state as arrays, loop by loop.

Each loop k at t = k * dt runs the reference engine's phases (``swarmnet.sim.reference``)
for all UAVs at once:

1. odometry of every UAV (``BatchOdometry``), the frames' validity checked as encoding would;
2. the radio: every broadcast decided for every receiver in one call, deliveries due by t
   handed over (``BatchRadio``) and taken into the neighbour tables (``NeighbourTables``);
3. every table pruned, every neighbour localized, Algorithm 1 for all UAVs in one
   call (compiled: ``swarmnet.sim.flock_compiled``; else ``swarm_step_batch``), and the
   vehicles flown (``Fleet``).

Same floating-point operations in the same order as the objects of the reference engine,
so the same trajectory hash, metrics and events (``tests/integration/test_sim_engines.py``).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import numpy as np

from swarmnet.core.exact import dist_to
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.types import Vec3
from swarmnet.evaluator import Evaluator
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.schedule import RadioEvent
from swarmnet.record import RunRecorder
from swarmnet.scenario import Scenario
from swarmnet.sim import flock_compiled, record_compiled
from swarmnet.sim.fleet import Fleet
from swarmnet.sim.neighbour_events import LoopEvents, loop_dicts, loop_order
from swarmnet.sim.odometry import BatchOdometry
from swarmnet.sim.radio import BatchRadio, Delivered
from swarmnet.sim.record_lists import RecordLists
from swarmnet.sim.result import Progress, SimResult, event_dict, radio_counters, t_axis
from swarmnet.sim.tables import NeighbourTables
from swarmnet.transport import validate

# Imported where used: the codec (with the wire messages) only for a frame that fails its
# check, the interpreted Algorithm 1 (batch_step, flocking) only when it is not compiled.


def simulate(
    scenario: Scenario,
    *,
    recorder: RunRecorder | None = None,
    progress: Progress | None = None,
) -> SimResult:
    """Run ``scenario`` in this process and return its trajectory and metrics."""
    ids = scenario.uav_ids
    n, loops, dt = len(ids), scenario.loops, scenario.swarm.loop_period_s
    params = scenario.swarm
    goal = scenario.goal.position if scenario.goal else None
    field_ = ObstacleField(scenario.obstacles)
    channel = RadioChannel(scenario.radio, scenario.seed)
    events: list[dict[str, Any]] = []

    def radio_event(t: float, event: RadioEvent, error: str | None) -> None:
        detail = event.describe() + ("" if error is None else f" refused: {error}")
        events.append(event_dict(t, "radio", None, detail))

    # Algorithm 1 compiled (flock_compiled: built ahead of time, or numba's JIT when the run
    # repays loading it); else swarm_step_batch.
    flock = (
        flock_compiled.make(n, field_, goal, scenario.altitude, params)
        if flock_compiled.worth_compiling(scenario)
        else None
    )
    # Once Algorithm 1 is compiled, the radio's, the tables' and the recorder's kernels load
    # in ~10 ms more (none of them alone repays loading numba).
    jit = flock is not None
    if jit and recorder is not None:
        record_compiled.install()
    radio = BatchRadio(channel, ids, scenario.schedule, radio_event, compiled=jit)
    rank = radio.rank
    sorted_ids = np.asarray(ids, np.int64)[np.argsort(rank)]
    id_list = list(ids)
    details = [f"neighbour {nid}" for nid in sorted_ids.tolist()]
    sensor = BatchOdometry(ids, scenario.odometry, scenario.seed, dt)
    tables = NeighbourTables(n, params, goal, compiled=jit)
    fleet = Fleet(scenario)
    sides: list[dict[int, int]] = [{} for _ in ids]
    per_loop = params.loop_period_s

    evaluator = Evaluator(scenario)
    record_lists = RecordLists(ids, sorted_ids)  # the recorder's id lists (sim.record_lists)
    # Without a recorder the joined/lost events become dicts only if read (sim.neighbour_events).
    deferred = LoopEvents(id_list, details) if recorder is None else None
    stats_every = max(1, round(1.0 / dt))
    for k in range(loops):
        t = k * dt
        true_position = fleet.position
        odom_position, odom_velocity = sensor.measure(true_position, fleet.velocity)
        _check_frames(ids, k, t, odom_position, odom_velocity, true_position)
        goal_distance = _goal_distances(odom_position, goal)
        got = radio.tick(t, k, odom_position, odom_velocity, true_position, goal_distance)
        accepted, joined = tables.hear(
            got.receiver, rank[got.sender], got.stamp, got.seq, got.position, got.velocity,
            got.goal_distance, t, then_prune=True,
        )  # fmt: skip
        tables.end_hearing(len(got.receiver))
        lost = tables.prune(t)
        target, velocity = _algorithm_1(
            tables, odom_position, goal_distance, odom_velocity * per_loop, t, sorted_ids, sides,
            field_, goal, scenario.altitude, scenario, flock,
        )  # fmt: skip
        fleet.fly(target, velocity, sensor.bias)
        t_end = (k + 1) * dt
        counts = tables.counts()
        found = evaluator.loop(k, t_end, ids, fleet.position, fleet.velocity, counts)
        events.extend(e.as_dict() for e in found)
        order = loop_order(rank, got, joined, lost)
        if order is not None:
            if deferred is None:
                events.extend(loop_dicts(t, id_list, details, order))
            else:
                deferred.add(len(events), t, order)
        if recorder is not None:
            _record(recorder, k, t_end, ids, record_lists, fleet, odom_position, tables, counts,
                    got, accepted, events)  # fmt: skip
            if (k + 1) % stats_every == 0 or k + 1 == loops:
                recorder.radio_stats(t_end, radio_counters(channel, 0))
        if progress is not None:
            progress(k + 1, loops)

    result_metrics = evaluator.finish()
    # Frames are never refused here: one per UAV and loop, and an invalid one stops the run.
    result_metrics["radio"] = radio_counters(channel, 0)
    made = events if deferred is None else partial(deferred.merged, events)  # picklable
    return SimResult(scenario, evaluator.trajectory, t_axis(scenario), result_metrics, made)


SMALL = 1000
"""Up to this many UAVs ``math.dist`` one by one is quicker than its array form (measured,
one core: 100 UAVs 18 against 93 us, 300: 73 against 139 us, 1000: 253 against 264 us)."""


def _goal_distances(position: np.ndarray, goal: Vec3 | None) -> np.ndarray:
    """(N,) ``math.dist`` of every odometry position to the goal: what ``SwarmAgent`` compares
    for its own and (as each reported it) for every neighbour's progress; zeros without one."""
    if goal is None:
        return np.zeros(len(position))
    if len(position) <= SMALL:
        return np.array([math.dist(p, goal) for p in position.tolist()])
    return dist_to(position, goal)


def _check_frames(
    ids: tuple[int, ...],
    seq: int,
    t: float,
    position: np.ndarray,
    velocity: np.ndarray,
    true_position: np.ndarray,
) -> None:
    """Raise what encoding the first invalid frame (in ``uav_ids`` order) raises, if any."""
    lim = validate.MAX_ABS_POSITION_M
    speed2 = velocity[:, 0] * velocity[:, 0] + velocity[:, 1] * velocity[:, 1]
    speed2 = speed2 + velocity[:, 2] * velocity[:, 2]
    # A NaN makes a max NaN, which fails its comparison: such a frame goes the slow way.
    if (
        np.abs(position).max(initial=0.0) <= lim
        and np.abs(true_position).max(initial=0.0) <= lim
        and speed2.max(initial=0.0) <= validate.MAX_SPEED_MPS * validate.MAX_SPEED_MPS
        and 0.0 <= t <= validate.MAX_STAMP_S
    ):
        return
    from swarmnet.core.types import Odometry
    from swarmnet.transport import codec
    from swarmnet.transport.messages import TxFrame

    for i in range(len(ids)):
        p, v, tp = position[i].tolist(), velocity[i].tolist(), true_position[i].tolist()
        odom = Odometry(ids[i], seq, t, (p[0], p[1], p[2]), (v[0], v[1], v[2]))
        codec.encode(TxFrame(odometry=odom, true_position=(tp[0], tp[1], tp[2])))


def _algorithm_1(
    tables: NeighbourTables,
    own_position: np.ndarray,
    own_goal_distance: np.ndarray,
    own_velocity: np.ndarray,
    t: float,
    sorted_ids: np.ndarray,
    sides: list[dict[int, int]],
    field_: ObstacleField,
    goal: Any,
    altitude: tuple[float, float],
    scenario: Scenario,
    flock: flock_compiled.CompiledFlock | None,
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) targets and new velocities (m/loop) of one Algorithm-1 step of every UAV:
    ``flock``'s compiled step if given, else ``swarm_step_batch`` (the same floats)."""
    entries, offset, nvel, stalled = tables.neighbours(own_position, own_goal_distance, t, t)
    # The tables' entries are sorted by receiver, then neighbour id: the rows' order.
    owner, nb_ids = entries.receiver, sorted_ids[entries.sender]
    if flock is not None:
        return flock.step(own_position, own_velocity, owner, nb_ids, offset, nvel, stalled)
    from swarmnet.core.batch_step import swarm_step_batch
    from swarmnet.core.neighbour_rows import NeighbourRows

    rows = NeighbourRows(owner, nb_ids, offset, nvel, stalled, len(own_position))
    step = swarm_step_batch(
        own_position, own_velocity, rows, field_, goal, altitude, scenario.swarm, sides
    )
    sides[:] = step.sides
    return step.target, step.velocity


def _record(
    recorder: RunRecorder,
    k: int,
    t: float,
    ids: tuple[int, ...],
    lists: RecordLists,
    fleet: Fleet,
    odom_position: np.ndarray,
    tables: NeighbourTables,
    counts: np.ndarray,
    got: Delivered,
    accepted: np.ndarray,
    events: list[dict[str, Any]],
) -> None:
    values = np.concatenate([fleet.position, fleet.velocity, odom_position], axis=1)
    neighbours, heard = lists.of_loop(
        tables.key, tables.n, counts, got.receiver, got.sender, accepted
    )
    recorder.loop_arrays(k, t, ids, values, neighbours, heard)
    recorder.record_events(events)
