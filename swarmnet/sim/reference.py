"""The reference engine of ``swarm sim``: every UAV stepped as an object, over an in-memory bus.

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

from typing import Any

import numpy as np

from swarmnet.core.geometry import ObstacleField
from swarmnet.evaluator import Evaluator
from swarmnet.node import UavNode
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.relay import MAX_FRAMES_PER_TICK, RadioRelay
from swarmnet.radio.schedule import RadioEvent
from swarmnet.record import RunRecorder, UavSample
from swarmnet.scenario import Scenario
from swarmnet.sim.result import RUN_ID, Progress, SimResult, event_dict, radio_counters, t_axis
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch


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
        events.append(event_dict(t, "radio", None, detail))

    nodes = [UavNode.create(scenario, uid, field_) for uid in scenario.uav_ids]
    by_id = {node.uav_id: node for node in nodes}
    now = [0.0]

    def hand_over(batch: RxBatch) -> None:
        by_id[batch.receiver].receive(batch, now[0])

    relay = RadioRelay(
        bus,
        channel,
        RUN_ID,
        schedule=scenario.schedule,
        on_event=radio_event,
        hand_over=hand_over,
        senders=frozenset(scenario.uav_ids),
        frames_per_tick=MAX_FRAMES_PER_TICK,
    )
    relay.start()

    loops, dt = scenario.loops, scenario.swarm.loop_period_s
    evaluator = Evaluator(scenario)
    ids = [node.uav_id for node in nodes]
    stats_every = max(1, round(1.0 / dt))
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
        found = evaluator.loop(
            k,
            t_end,
            ids,
            np.array([node.vehicle.position for node in nodes], dtype=float).reshape(-1, 3),
            np.array([node.vehicle.velocity for node in nodes], dtype=float).reshape(-1, 3),
            [len(node.agent.table) for node in nodes],
        )
        events.extend(e.as_dict() for e in found)
        for node in nodes:
            for e in node.agent.events:
                events.append(event_dict(e.t, e.kind, e.uav_id, f"neighbour {e.neighbour_id}"))
            node.agent.events.clear()
        if recorder is not None:
            _record(recorder, k, t_end, nodes, events)
            # The radio's counters about once a second (as the runtime's radio publishes them).
            if (k + 1) % stats_every == 0 or k + 1 == loops:
                recorder.radio_stats(t_end, radio_counters(channel, relay.rejects.total))
        if progress is not None:
            progress(k + 1, loops)
    relay.close()
    bus.close()

    result_metrics = evaluator.finish()
    result_metrics["radio"] = radio_counters(channel, relay.rejects.total)
    return SimResult(scenario, evaluator.trajectory, t_axis(scenario), result_metrics, events)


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
    heard = {node.uav_id: node.take_heard() for node in nodes}
    recorder.loop(k, t, samples, neighbours, heard)
    recorder.record_events(events)
