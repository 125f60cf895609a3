"""A lockstep ``swarm run`` writes the same ``run.mcap`` byte for byte, run after run.

The radio's stats (and the run's events) used to be written as Zenoh delivered them, between
the loops, so two runs of one scenario placed them differently (``swarmnet.runtime.
record_order``). Two radio shards make the arrival race wider: their stats are summed in the
order they are taken.
"""

from __future__ import annotations

import pytest
from conftest import SwarmRunner

pytestmark = pytest.mark.multiprocess

FLIGHT = ("nav_3d_5", "--duration", "8", "--clock", "lockstep", "--headless", "--radio-shards", "2")


def test_two_lockstep_runs_write_the_same_bytes(swarm_out: SwarmRunner) -> None:
    first = swarm_out("run", *FLIGHT, name="first").finish(120)
    second = swarm_out("run", *FLIGHT, name="second").finish(120)
    assert first.metrics() == second.metrics()
    recorded = first.recording()
    assert len(recorded.loops) == 80 and recorded.radio_stats[-1][1]["delivered"] > 0
    a, b = (first.out / "run.mcap").read_bytes(), (second.out / "run.mcap").read_bytes()
    differ = next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), -1)
    assert a == b, f"{len(a)} and {len(b)} bytes, the first difference at byte {differ}"
