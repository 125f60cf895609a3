"""What a dead recorder missed, written by the launcher into a last segment of the recording.

A SIGKILLed recorder loses its unflushed chunk (at most ~1 s, ``RunRecorder``'s flush policy)
and everything published until its restart is up (the backoff plus a process start: 1-3 s on
a loaded host). The launcher receives every truth message too, so it keeps them
(``TruthArchive``) and, when the run ends after a recorder restart, writes the (loop, UAV)
samples that no segment holds into one more segment (``run-N.mcap``). ``read_run_folder``
merges the segments by loop, so ``swarm plot`` and the reader see the whole run. The filled
loops carry states and neighbours; the events the recorder derives (joins, collisions) are
not re-derived for them (``metrics.json`` has the collisions of the whole run).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from swarmnet.record import RunRecorder, UavSample
from swarmnet.scenario import Scenario
from swarmnet.segments import next_segment, read_run_folder, segment_paths
from swarmnet.transport.messages import TruthState


class TruthArchive:
    """Every truth message of the run by (loop, UAV); the first one of a cell is kept."""

    def __init__(self) -> None:
        self.truths: dict[tuple[int, int], TruthState] = {}

    def add(self, truth: TruthState) -> None:
        """Keep ``truth`` unless its (loop, UAV) cell already has one."""
        self.truths.setdefault((truth.seq, truth.uav_id), truth)

    def missing_from(self, recorded: set[tuple[int, int]]) -> dict[int, list[TruthState]]:
        """The archived samples not in ``recorded``, by loop."""
        out: dict[int, list[TruthState]] = {}
        for cell, truth in sorted(self.truths.items()):
            if cell not in recorded:
                out.setdefault(cell[0], []).append(truth)
        return out


def recorded_samples(
    truths: Sequence[TruthState],
) -> tuple[list[UavSample], dict[int, tuple[int, ...]]]:
    """A loop's truth messages as a recording keeps them, the recorder's and this backfill's
    alike: a sample each (its odometry the truth where the UAV sent none) and whom each UAV
    listed as its neighbours."""
    samples = [
        UavSample(
            s.uav_id,
            s.position,
            s.velocity,
            s.odom_position if s.odom_position is not None else s.position,
        )
        for s in truths
    ]
    return samples, {s.uav_id: tuple(s.neighbour_ids or ()) for s in truths}


def recorded_cells(folder: Path) -> set[tuple[int, int]]:
    """(loop, UAV) of every sample in the folder's segments."""
    if not segment_paths(folder):
        return set()
    data = read_run_folder(folder)
    cells = set()
    for row, loop in enumerate(data.loops):
        for col, uid in enumerate(data.uav_ids):
            if data.positions[row, col, 0] == data.positions[row, col, 0]:  # not NaN
                cells.add((int(loop), uid))
    return cells


def write_fill(
    folder: Path,
    scenario: Scenario,
    archive: TruthArchive,
    *,
    epoch_ns: int,
    time_base: str,
) -> tuple[Path | None, int]:
    """Write the archived samples the recording lacks; (the segment or None, samples written)."""
    missing = archive.missing_from(recorded_cells(folder))
    if not missing:
        return None, 0
    path = next_segment(folder)
    dt = scenario.swarm.loop_period_s
    written = 0
    with RunRecorder(path, scenario.meta(), epoch_ns=epoch_ns, time_base=time_base) as rec:
        rec.event(
            0.0, "backfill", None, f"{sum(map(len, missing.values()))} sample(s) from swarm run"
        )
        for loop, truths in sorted(missing.items()):
            samples, neighbours = recorded_samples(truths)
            rec.loop(loop, (loop + 1) * dt, samples, neighbours)
            written += len(samples)
    return path, written
