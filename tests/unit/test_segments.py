"""A recording in segments: naming, merging, the launcher's backfill, the docs' reader snippet."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder, UavSample, read_run
from swarmnet.runtime.backfill import TruthArchive, recorded_cells, write_fill
from swarmnet.segments import next_segment, read_run_folder, segment_paths
from swarmnet.transport.messages import TruthState

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", duration_s=20.0)


def _truth(uid: int, k: int) -> TruthState:
    p = (float(k), float(uid), 5.0)
    return TruthState(uid, k, k * 0.1, p, (1.0, 0.0, 0.0), odom_position=p, neighbour_ids=(0,))


def _write(path: Path, loops: range, uavs: tuple[int, ...] = (0, 1, 2, 3, 4)) -> None:
    with RunRecorder(path, SCENARIO.meta()) as rec:
        for k in loops:
            samples = [
                UavSample(u, (float(k), float(u), 5.0), (1.0, 0.0, 0.0), (k, u, 5.0)) for u in uavs
            ]
            rec.loop(k, (k + 1) * 0.1, samples, {u: (0,) for u in uavs})


def test_segments_are_named_in_order_and_merged_by_loop(tmp_path: Path) -> None:
    assert next_segment(tmp_path).name == "run.mcap"
    _write(tmp_path / "run.mcap", range(0, 50))
    assert next_segment(tmp_path).name == "run-1.mcap"
    _write(tmp_path / "run-1.mcap", range(70, 200))
    _write(next_segment(tmp_path), range(45, 75), uavs=(0, 1))  # overlaps both
    assert [p.name for p in segment_paths(tmp_path)] == ["run.mcap", "run-1.mcap", "run-2.mcap"]
    data = read_run_folder(tmp_path)
    assert list(data.loops) == list(range(200))
    gap = np.isnan(data.positions[:, :, 0])
    assert gap[50:70].sum() == 20 * 3  # loops 50-69 only for UAVs 0 and 1
    assert gap.sum() == 60
    assert data.positions[60, 1, 0] == 60.0
    assert len(read_run(tmp_path / "run.mcap").loops) == 50  # each segment alone is whole


def test_the_backfill_writes_exactly_what_no_segment_holds(tmp_path: Path) -> None:
    _write(tmp_path / "run.mcap", range(0, 50))
    _write(tmp_path / "run-1.mcap", range(66, 200))
    archive = TruthArchive()
    for k in range(200):
        for u in range(5):
            archive.add(_truth(u, k))
    path, samples = write_fill(tmp_path, SCENARIO, archive, epoch_ns=0, time_base="realtime")
    assert path is not None and path.name == "run-2.mcap" and samples == 16 * 5
    assert len(recorded_cells(tmp_path)) == 200 * 5
    data = read_run_folder(tmp_path)
    assert not np.isnan(data.positions).any()
    assert write_fill(tmp_path, SCENARIO, archive, epoch_ns=0, time_base="realtime") == (None, 0)


def _doc_snippet() -> str:
    text = (ROOT / "docs" / "formats.md").read_text()
    after = text.split("Python, without swarmnet", 1)[1]
    match = re.search(r"```python\n(.*?)```", after, re.S)
    assert match, "the reader snippet is gone from docs/formats.md"
    return match.group(1)


def test_the_docs_reader_snippet_reads_a_truncated_file_and_every_segment(tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    _write(whole, range(0, 200))
    folder = tmp_path / "run"
    folder.mkdir()
    data = whole.read_bytes()
    (folder / "run.mcap").write_bytes(data[: int(len(data) * 0.6)])  # a killed recorder's file
    expected = len(read_run(folder / "run.mcap").loops)
    assert 50 < expected < 200
    cwd = os.getcwd()
    try:
        os.chdir(folder)
        scope: dict[str, object] = {}
        exec(compile(_doc_snippet(), "docs/formats.md", "exec"), scope)
        assert scope["loops"] == list(range(expected))
        _write(folder / "run-1.mcap", range(expected - 5, 200))  # a restarted recorder
        scope = {}
        exec(compile(_doc_snippet(), "docs/formats.md", "exec"), scope)
        assert scope["loops"] == list(range(200))
        states = scope["states"]
        assert isinstance(states, dict) and all(len(row) == 5 for row in states.values())
    finally:
        os.chdir(cwd)


def test_make_reader_reads_nothing_of_a_truncated_file(tmp_path: Path) -> None:
    """Why the snippet does not use make_reader: the figure the issue measured."""
    from mcap.reader import make_reader

    whole = tmp_path / "whole.mcap"
    _write(whole, range(0, 200))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(whole.read_bytes()[: int(whole.stat().st_size * 0.6)])
    got = 0
    with cut.open("rb") as f, pytest.raises(Exception):  # noqa: B017, PT011
        for _ in make_reader(f).iter_messages(topics=["/swarm/states"]):
            got += 1
    assert got < len(read_run(cut).loops)
