"""Safe when overloaded (issue 13, point 4): more UAV processes than the cores carry.

96 kinematic UAV processes, realtime, on this machine's 2 cores (shared with whatever else
runs): data comes late and loops overrun, and the UAVs act on it (``swarmnet.core.staleness``:
a wider separation and a shorter loop distance), so the swarm gets slower, not into
collisions. The flight is bounded (25 s simulated); the fixture kills every process it started
when the test ends, whatever happened.
"""

from __future__ import annotations

import pytest
from conftest import SwarmRunner

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]

UAVS = 96
FLIGHT_S = 25


def test_96_kinematic_processes_on_two_cores_do_not_collide(swarm_out: SwarmRunner) -> None:
    spread = round(2.0 * UAVS ** (1 / 3) * 1.5, 1)  # the benchmarks' spawn density
    run = swarm_out(
        "run", "nav_3d_5", "--uavs", str(UAVS), "--clock", "realtime", "--headless",
        "--duration", str(FLIGHT_S), "--set", f"groups.0.spread_m={spread}",
    )  # fmt: skip
    code = run.wait(FLIGHT_S + 300)
    metrics = run.metrics()
    goal, timing = metrics["goal"], metrics["timing"]
    print(
        f"\n{UAVS} UAV processes: exit {code}, collisions {metrics['collisions']}, "
        f"penetrations {metrics['obstacle_penetrations']}, min pair distance "
        f"{metrics['min_pair_distance_m']:.2f} m, reached the goal {goal['reached']}/{UAVS} "
        f"(all at {goal['all_reached_at_s']}), mean goal distance {goal['distance_mean_m']:.1f} "
        f"m, overrun {timing['loop_overrun_ratio']:.3f}, odometry age p50/p99 "
        f"{timing['odom_age_p50_ms']:.0f}/{timing['odom_age_p99_ms']:.0f} ms"
    )
    assert metrics["collisions"] == 0
    assert metrics["obstacle_penetrations"] == 0
    # Exit 1 is a collision or penetration; 3 an infrastructure failure (a lost process).
    assert code == 0, run.stderr()
