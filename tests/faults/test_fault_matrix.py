"""The rest of the fault matrix (issue 10): UAV faults, a CPU hog, a partition, as [[faults]].

Each row is one short realtime ``nav_3d_5`` run (20 s, faults at 4 s) and checks what the
README's matrix reports: survivors 0 collisions, the exit code and ``metrics.json`` match what
happened, and the recording (every segment) lost at most 1 s of any survivor. The radio,
router, recorder and launcher rows are in ``test_fault_schedule.py``; the measured table comes
from ``benchmarks/bench_fault_matrix.py`` (30 s runs, goal reached).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SwarmRunner

pytestmark = [pytest.mark.multiprocess, pytest.mark.slow]
T = 4.0
ROWS = {
    "kill_1_uav": ([f'faults=[{{t_s={T}, action="kill", target="uav2"}}]'], [2], ["lost"]),
    "kill_a_third": (
        [f'faults=[{{t_s={T}, action="kill", target="uav1"}}, '
         f'{{t_s={T}, action="kill", target="uav3"}}]'],
        [1, 3],
        ["lost", "lost"],
    ),
    "sigstop_uav_5_s": (
        [f'faults=[{{t_s={T}, action="stop", target="uav2", duration_s=5.0}}]'], [], ["survived"]
    ),
    "cpu_hog_10_s": (
        [f'faults=[{{t_s={T}, action="cpu_hog", target="host", duration_s=10.0}}]'],
        [],
        ["survived"],
    ),
    "partition_and_heal": (
        [f'radio_schedule=[{{t_s={T}, action="partition", groups=[[0, 1], [2, 3, 4]]}}, '
         f'{{t_s={T + 6}, action="heal"}}]'],
        [],
        [],
    ),
}  # fmt: skip


@pytest.mark.parametrize("row", sorted(ROWS))
def test_fault_matrix_row(row: str, swarm_out: SwarmRunner) -> None:
    sets, lost, outcomes = ROWS[row]
    args = ["run", "nav_3d_5", "--headless", "--duration", "20"]
    for item in sets:
        args += ["--set", item]
    launcher = swarm_out(*args).finish(120)
    metrics, runtime = launcher.metrics(), launcher.runtime()
    assert runtime["lost"] == lost
    assert [f["outcome"] for f in metrics["faults"]] == outcomes
    assert metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0
    assert metrics["aborted"] is None and metrics["infrastructure"] == []
    survivors = [u for u in range(5) if u not in lost]
    for u in survivors:
        assert runtime["processes"][f"uav{u}"]["exit"] == 0
    data = launcher.folder()
    rows = {int(k): i for i, k in enumerate(data.loops)}
    frozen = row == "sigstop_uav_5_s"
    for u in survivors:
        col = data.uav_ids.index(u)
        missing = sum(
            1 for k in range(200) if k not in rows or np.isnan(data.positions[rows[k], col, 0])
        )
        # A UAV frozen 5 s flies no loops meanwhile (excused in the verdict, not a recording loss).
        allowed = 10 + (60 if frozen and u == 2 else 0)
        assert missing <= allowed, f"UAV {u}: {missing * 0.1:.1f} s of recording lost"
    if row == "partition_and_heal":
        assert metrics["components"] == 1  # healed: one swarm again at the end
