"""MCAP run recording: round trip, crash and truncation recovery, determinism, plain mcap."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from swarmnet.core.types import Box, Cylinder, Obstacle
from swarmnet.errors import ConfigError
from swarmnet.record import SIM_EPOCH_NS, RunRecorder, UavSample, read_run
from swarmnet.scenario import obstacle_to_meta, obstacles_from_meta

REPO = Path(__file__).resolve().parents[2]
DT = 0.1
META: dict[str, Any] = {
    "name": "synthetic",
    "seed": 7,
    "uavs": 3,
    "mode": "3d",
    "loop_rate": 10.0,
    "uav_radius": 0.4,
    "separation_distance": 4.0,
    "goal": [20.0, 0.0, 5.0],
    "goal_tolerance": 2.0,
    "obstacles": [
        {"type": "cylinder", "x": 10.0, "y": 0.5, "radius": 1.0, "z_min": 0.0, "z_max": 30.0},
        {"type": "box", "center": [15.0, -6.0, 5.0], "size": [1.0, 4.0, 10.0]},
    ],
    "radio_range": 50.0,
}


def sample(uav: int, k: int) -> UavSample:
    """A deterministic, non-trivial state of ``uav`` at loop ``k``."""
    t = k * DT
    return UavSample(
        uav_id=uav,
        position=(0.5 * t + uav, math.sin(t + uav), 5.0 + 0.1 * uav),
        velocity=(0.5, math.cos(t + uav), 0.0),
        odom_position=(0.5 * t + uav + 0.01, math.sin(t + uav) - 0.02, 5.0),
    )


def record(path: Path, loops: int = 40, close: bool = True) -> RunRecorder:
    """Three UAVs (ids 1, 2, 5); UAV 2 dies at loop 20 and an event says so."""
    rec = RunRecorder(path, META)
    for k in range(loops):
        ids = [1, 2, 5] if k < 20 else [1, 5]
        nbrs = {i: tuple(j for j in ids if j != i) for i in ids}
        rec.loop(k, k * DT, [sample(i, k) for i in ids], nbrs)
        if k == 20:
            rec.event(k * DT, "lost", 2, "no odometry for 1.0 s")
    rec.event(loops * DT, "rejected", None, "bad payload from unknown sender")
    if close:
        rec.close()
    return rec


def test_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    record(path)
    run = read_run(path)
    assert run.meta == META
    assert run.loops.tolist() == list(range(40))
    np.testing.assert_allclose(run.t, np.arange(40) * DT)
    assert run.uav_ids == (1, 2, 5)
    assert run.positions.shape == run.velocities.shape == run.odom_positions.shape == (40, 3, 3)
    # JSON floats round-trip exactly.
    assert tuple(run.positions[13, 2]) == sample(5, 13).position
    assert tuple(run.velocities[13, 1]) == sample(2, 13).velocity
    assert tuple(run.odom_positions[13, 0]) == sample(1, 13).odom_position
    # UAV 2 died at loop 20: NaN from then on, the others unaffected.
    assert np.isnan(run.positions[20:, 1]).all()
    assert np.isfinite(run.positions[:20]).all()
    assert np.isfinite(run.positions[:, [0, 2]]).all()
    assert run.neighbours[0] == {1: (2, 5), 2: (1, 5), 5: (1, 2)}
    assert run.neighbours[30] == {1: (5,), 5: (1,)}
    assert run.events == [
        {"t": 2.0, "kind": "lost", "uav_id": 2, "detail": "no odometry for 1.0 s"},
        {"t": 4.0, "kind": "rejected", "uav_id": None, "detail": "bad payload from unknown sender"},
    ]


def test_non_finite_state_is_recorded_as_null_and_read_as_nan(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with RunRecorder(path, META) as rec:
        rec.loop(0, 0.0, [UavSample(1, (math.nan, 0.0, 1.0), (math.inf, 0, 0), (0, 0, 0))], {})
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic in ("/swarm/states", "/uav/1/pose"):
                assert b"NaN" not in message.data and b"Infinity" not in message.data
    run = read_run(path)
    assert np.isnan(run.positions[0, 0, 0]) and run.positions[0, 0, 2] == 1.0
    assert np.isnan(run.velocities[0, 0, 0])


def test_file_without_close_reads_up_to_last_flushed_chunk(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    rec = record(path, loops=35, close=False)  # the file is open, as if the process had died
    run = read_run(path)
    # Flushed at least every 1 s of simulated time (10 loops): at most that much is missing.
    assert 35 - 11 <= len(run.loops) < 35
    assert run.loops.tolist() == list(range(len(run.loops)))
    assert run.meta == META
    rec.close()
    assert len(read_run(path).loops) == 35


def test_sigkilled_writer_leaves_a_readable_file(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    script = textwrap.dedent(
        f"""
        import os, signal
        from pathlib import Path
        from swarmnet.record import RunRecorder, UavSample
        rec = RunRecorder(Path({str(path)!r}), {{"name": "killed", "seed": 1}})
        for k in range(57):
            rec.loop(k, k * 0.1, [UavSample(1, (k, 0.0, 1.0), (1.0, 0, 0), (k, 0, 1))], {{1: ()}})
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", script], env=env, start_new_session=True)
    try:
        assert proc.wait(timeout=30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)
    run = read_run(path)
    assert run.meta == {"name": "killed", "seed": 1}
    assert 57 - 11 <= len(run.loops) < 57
    assert run.positions[:, 0, 0].tolist() == [float(k) for k in range(len(run.loops))]


def test_truncated_file_reads_a_prefix_at_every_cut(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    record(full)
    data = full.read_bytes()
    cut_file = tmp_path / "cut.mcap"
    counts = []
    for cut in range(8, len(data), max(1, len(data) // 60)):
        cut_file.write_bytes(data[:cut])
        run = read_run(cut_file)
        counts.append(len(run.loops))
        assert run.loops.tolist() == list(range(len(run.loops)))
        assert run.positions.shape == (len(run.loops), len(run.uav_ids), 3)
    assert counts == sorted(counts), "a longer prefix never yields fewer loops"
    assert counts[0] == 0 and counts[-1] == 40
    # Cut one byte short of the end (footer magic torn): every loop is still there.
    cut_file.write_bytes(data[:-1])
    assert len(read_run(cut_file).loops) == 40


def test_same_inputs_give_byte_identical_files(tmp_path: Path) -> None:
    record(tmp_path / "a.mcap")
    record(tmp_path / "b.mcap")
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "b.mcap").read_bytes()


def test_plain_mcap_reader_sees_json_schema_topics(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    record(path)
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        for schema in summary.schemas.values():
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        topics = {c.topic for c in summary.channels.values()}
        assert {"/swarm/states", "/swarm/neighbours", "/swarm/events", "/swarm/scenario"} <= topics
        assert {"/uav/1/pose", "/uav/2/pose", "/uav/5/pose"} <= topics
        counts: dict[str, int] = {}
        for _, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            json.loads(message.data)  # every payload is valid JSON
            if channel.topic == "/swarm/states":
                assert (
                    message.log_time
                    == message.publish_time
                    == SIM_EPOCH_NS + round(message.sequence * 1e8)
                )
        assert counts["/swarm/states"] == 40 and counts["/uav/2/pose"] == 20
        assert counts["/swarm/scenario"] == 1 and counts["/swarm/events"] == 2
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert json.loads(metadata["scenario"]["json"]) == META
    assert metadata["scenario"]["name"] == "synthetic"
    assert metadata["swarmnet"] == {
        "record_format": "4",
        "time": "sim",
        "epoch_ns": str(SIM_EPOCH_NS),
    }


def test_recorder_contract(tmp_path: Path) -> None:
    rec = RunRecorder(tmp_path / "run.mcap", META)
    with pytest.raises(ValueError, match="finite"):
        rec.loop(0, -1.0, [], {})
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        rec.event(0.0, "joined", 1, "")
    with pytest.raises(ValueError, match="JSON"):
        RunRecorder(tmp_path / "bad.mcap", {"obstacles": {Cylinder(0, 0, 1)}})


def test_read_run_names_a_missing_or_foreign_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="nowhere.mcap"):
        read_run(tmp_path / "nowhere.mcap")
    (tmp_path / "text.mcap").write_text("not mcap at all")
    with pytest.raises(ConfigError, match="not an MCAP file"):
        read_run(tmp_path / "text.mcap")


def test_obstacle_meta_round_trip() -> None:
    obstacles: list[Obstacle] = [Cylinder(1.0, 2.0, 0.5, 0.0, 12.0), Box((3, 4, 5), (1, 2, 3))]
    meta = {"obstacles": [obstacle_to_meta(o) for o in obstacles]}
    assert obstacles_from_meta(json.loads(json.dumps(meta))) == obstacles
    with pytest.raises(ConfigError, match=r"obstacles\[0\]"):
        obstacles_from_meta({"obstacles": [{"type": "sphere"}]})


def test_radio_stats_and_heard_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    with RunRecorder(path, META) as rec:
        for k in range(3):
            rec.loop(k, k * DT, [sample(1, k), sample(2, k)], {1: (2,), 2: (1,)}, {1: (2,), 2: ()})
        rec.radio_stats(0.2, {"sent": 6, "delivered": 5, "dropped_loss": 1})
        rec.radio_stats(0.1, {"sent": 4, "delivered": 4})
    run = read_run(path)
    assert run.heard == [{1: (2,), 2: ()}] * 3
    assert run.radio_stats == [
        (0.1, {"delivered": 4, "sent": 4}),
        (0.2, {"delivered": 5, "dropped_loss": 1, "sent": 6}),
    ]
    # A recording without them reads as None / empty.
    record(tmp_path / "old.mcap")
    old = read_run(tmp_path / "old.mcap")
    assert old.heard is None and old.radio_stats == []


def test_events_in_batches_are_the_events_one_by_one(tmp_path: Path) -> None:
    """``record_events`` (a run's growing list, a batch per time) writes the file ``event``
    writes one call at a time, marks each entry, and records nothing twice."""
    from swarmnet.record.loop_text import event_json

    events: list[dict[str, Any]] = []
    paths = {mode: tmp_path / f"{mode}.mcap" for mode in ("batch", "single")}
    recs = {mode: RunRecorder(path, META) for mode, path in paths.items()}
    for k in range(30):
        t = k * DT
        for n in range(k % 4):  # some loops without events, some with several
            uav = None if n == 2 else 1 + n
            events.append({"t": t, "kind": "joined", "uav_id": uav, "detail": f"neighbour {n}"})
        events.append({"t": t + DT, "kind": "radio", "uav_id": None, "detail": 'x "é"\n'})
        for rec in recs.values():
            rec.loop(k, t + DT, [sample(1, k), sample(2, k)], {1: (2,), 2: (1,)})
        recs["batch"].record_events(events)
        for e in events[len(events) - (k % 4) - 1 :]:
            recs["single"].event(e["t"], e["kind"], e["uav_id"], e["detail"])
    recs["batch"].record_events(events)  # nothing new: nothing written
    for rec in recs.values():
        rec.close()
    assert all(e["recorded"] for e in events)
    assert paths["batch"].read_bytes() == paths["single"].read_bytes()
    assert len(read_run(paths["batch"]).events) == len(events)
    for t, uav, detail in ((3, None, "a"), (0.1, 7, 'q"\\\u00e9'), (2.5, None, "")):
        want = json.dumps(
            {"t": t, "kind": "k", "uav_id": uav, "detail": detail}, separators=(",", ":")
        )
        assert event_json(t, "k", uav, detail) == want.encode()


def test_a_big_swarm_unclosed_holds_whole_loops(tmp_path: Path) -> None:
    """400 UAVs with 40 neighbours each: chunks close at the 4 MiB cap, not only every 1 s, and
    a file left open (a crash) still reads as whole loops up to its last chunk."""
    path = tmp_path / "run.mcap"
    rec = RunRecorder(path, META)
    ids = list(range(400))
    nbrs = {i: tuple((i + d) % 400 for d in range(1, 41)) for i in ids}
    for k in range(12):
        rec.loop(k, k * DT, [sample(i, k) for i in ids], nbrs, nbrs)
    run = read_run(path)  # not closed: what a killed process leaves
    assert 1 <= len(run.loops) < 12, "some chunk closed by size before the 1 s flush"
    assert run.loops.tolist() == list(range(len(run.loops)))
    assert not np.isnan(run.positions).any(), "every loop read is whole"
    assert all(len(n) == 400 for n in run.neighbours)
    rec.close()
    assert len(read_run(path).loops) == 12


def test_a_format_2_file_still_reads(tmp_path: Path) -> None:
    """Format 2 drew the radio graph with two points per segment; ``read_run`` (and so
    ``swarm plot`` and ``swarm replay``) reads such a file as before."""
    from mcap.writer import Writer

    from swarmnet.record import SCHEMAS

    path = tmp_path / "old.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start("", "swarmnet record format 2")
        w.add_metadata("swarmnet", {"record_format": "2", "time": "sim", "epoch_ns": "0"})
        w.add_metadata("scenario", {"json": json.dumps(META)})
        ch = {}
        for topic, schema in (("/swarm/states", "swarmnet.SwarmStates"),
                              ("/swarm/neighbours", "swarmnet.Neighbours"),
                              ("/swarm/radio", "foxglove.SceneUpdate")):  # fmt: skip
            sid = w.register_schema(schema, "jsonschema", json.dumps(SCHEMAS[schema]).encode())
            ch[topic] = w.register_channel(topic, "json", sid)
        p = {"x": 1.0, "y": 2.0, "z": 3.0}
        q = {"x": 4.0, "y": 2.0, "z": 3.0}
        for k in range(3):
            ns = SIM_EPOCH_NS + (k + 1) * 100_000_000
            uavs = [{"id": 1, "position": p, "velocity": p, "odom_position": p},
                    {"id": 2, "position": q, "velocity": q, "odom_position": q}]  # fmt: skip
            state = {"loop": k, "t": (k + 1) * DT, "uavs": uavs}
            nbrs = {"loop": k, "t": (k + 1) * DT, "neighbours": [
                {"id": 1, "ids": [2], "count": 1}, {"id": 2, "ids": [1], "count": 1}]}  # fmt: skip
            line = {"type": 2, "points": [p, q], "indices": []}
            radio = {"deletions": [], "entities": [{"id": "links", "lines": [line]}]}
            for topic, msg in (("/swarm/states", state), ("/swarm/neighbours", nbrs),
                               ("/swarm/radio", radio)):  # fmt: skip
                w.add_message(ch[topic], ns, json.dumps(msg).encode(), ns, k)
        w.finish()
    run = read_run(path)
    assert run.loops.tolist() == [0, 1, 2] and run.uav_ids == (1, 2)
    assert run.neighbours[2] == {1: (2,), 2: (1,)}
    assert run.positions[1, 1].tolist() == [4.0, 2.0, 3.0]
