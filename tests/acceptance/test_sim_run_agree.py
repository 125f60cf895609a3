"""One evaluation: ``swarm sim`` and a lockstep ``swarm run`` report the same flight alike.

Both fly ``cylinder_3d_5`` with the multirotor stack and seed 3, bit for bit the same
trajectory; every ``metrics.json`` value must then be equal except those that describe the
runner rather than the flight: ``clock``, ``timing`` and ``security`` (whether a network run's
router authenticated its processes; ``null`` in one process).
"""

from __future__ import annotations

import pytest
from conftest import SwarmRunner

RUNNER_KEYS = {"clock", "timing", "security"}
ARGS = ("cylinder_3d_5", "--fidelity", "multirotor", "--seed", "3")


@pytest.mark.slow
@pytest.mark.multiprocess
def test_sim_and_lockstep_run_write_equal_metrics(swarm_out: SwarmRunner) -> None:
    sim = swarm_out("sim", *ARGS, "--quiet", name="sim")
    assert sim.wait(120) == 0, sim.stderr()
    run = swarm_out("run", *ARGS, "--clock", "lockstep", "--headless", name="run")
    assert run.wait(240) == 0, run.stderr()
    flown, ran = sim.metrics(), run.metrics()
    assert ran["clock"] == "lockstep" and flown["clock"] == "sim"
    assert set(flown) == set(ran)
    differing = {
        k: (flown[k], ran[k]) for k in flown if k not in RUNNER_KEYS and flown[k] != ran[k]
    }
    assert differing == {}
    # The keys that once differed between the two evaluations are there and mean something.
    assert flown["min_obstacle_distance_m"] is not None
    assert flown["radio"]["sent"] > 0
