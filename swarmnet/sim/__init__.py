"""``swarm sim``: every UAV of a scenario flown in this process, loop by loop.

Two engines give the same run bit for bit (``tests/integration/test_sim_engines.py``: the
same ``trajectory_sha256``, ``metrics.json`` numbers and events on every world):

``batch`` (default, ``swarmnet.sim.batch``)
    the swarm's state as arrays: odometry, radio decisions for all senders at once,
    pending deliveries, every neighbour table, the kinematic vehicles;
``reference`` (``swarmnet.sim.reference``)
    one ``UavNode`` object per UAV over a ``MemoryBus`` and the ``RadioRelay``: the same
    objects a ``swarm uav`` process and the radio run, the definition the batch engine is
    checked against.

Nothing here reads a clock: a run is a pure function of the scenario (and its seed).
"""

from __future__ import annotations

from swarmnet.record import RunRecorder
from swarmnet.scenario import Scenario
from swarmnet.sim.result import RUN_ID, Progress, SimResult, radio_counters, t_axis

ENGINES = ("batch", "reference")
"""The engines ``simulate`` (and ``swarm sim --engine``) accept; the first is the default."""

__all__ = ["ENGINES", "RUN_ID", "Progress", "SimResult", "radio_counters", "simulate", "t_axis"]


def simulate(
    scenario: Scenario,
    *,
    recorder: RunRecorder | None = None,
    progress: Progress | None = None,
    engine: str = "batch",
) -> SimResult:
    """Run ``scenario`` in this process and return its trajectory and metrics."""
    if engine == "batch":
        from swarmnet.sim import batch

        return batch.simulate(scenario, recorder=recorder, progress=progress)
    if engine == "reference":
        from swarmnet.sim import reference

        return reference.simulate(scenario, recorder=recorder, progress=progress)
    raise ValueError(f"engine: must be one of {', '.join(ENGINES)}, got {engine!r}")
