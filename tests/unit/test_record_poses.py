"""Record format 4: a large swarm's poses as one ``/swarm/poses`` message a loop."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from foxglove_check import to_foxglove
from mcap.reader import make_reader

from swarmnet.record import POSE_TOPICS_MAX, RunRecorder, UavSample, read_run


def _record(path: Path, n: int, meta: dict[str, Any], **options: Any) -> None:
    ids = list(range(3, 3 + n))
    table = {u: tuple(v for v in ids if v != u)[:5] for u in ids}
    with RunRecorder(path, meta, **options) as rec:
        for k in range(4):
            samples = [UavSample(u, (u + 0.1 * k, 2.0, 5.0), (math.cos(u), math.sin(u), 0.0),
                                 (u, 2.0, 5.0)) for u in ids]  # fmt: skip
            if k == 2:  # a diverged UAV: not drawn, the others still are
                s = samples[1]
                samples[1] = UavSample(s.uav_id, (math.nan, 0.0, 0.0), s.velocity, s.position)
            if k == 3:  # standing still: the identity heading
                s = samples[0]
                samples[0] = UavSample(s.uav_id, s.position, (0.0, 0.0, 1.0), s.odom_position)
            rec.loop(k, 0.1 * (k + 1), samples, table, table)


def _messages(path: Path) -> tuple[dict[str, str], list[tuple[str, Any]]]:
    with path.open("rb") as f:
        reader = make_reader(f)
        schemas = {c.topic: s.name for s, c, _ in reader.iter_messages()}
        f.seek(0)
        msgs = [(c.topic, json.loads(m.data)) for _, c, m in make_reader(f).iter_messages()]
    return schemas, msgs


@pytest.mark.parametrize("sized_by", ["meta", "first loop"])
def test_a_large_swarm_has_one_poses_message_a_loop(tmp_path: Path, sized_by: str) -> None:
    n = POSE_TOPICS_MAX + 1
    meta: dict[str, Any] = {"name": "big"} | ({"uavs": n} if sized_by == "meta" else {})
    _record(tmp_path / "run.mcap", n, meta)
    schemas, msgs = _messages(tmp_path / "run.mcap")
    assert not [t for t in schemas if t.startswith("/uav/")]
    assert schemas["/swarm/poses"] == "foxglove.PosesInFrame"
    poses = [m for topic, m in msgs if topic == "/swarm/poses"]
    states = [m for topic, m in msgs if topic == "/swarm/states"]
    assert len(poses) == len(states) == 4
    for pose, state in zip(poses, states, strict=True):
        to_foxglove("foxglove.PosesInFrame", pose)  # Foxglove's own message: fields and types
        drawn = [u for u in state["uavs"] if u["position"]["x"] is not None]
        assert [p["position"] for p in pose["poses"]] == [u["position"] for u in drawn]
        for p, u in zip(pose["poses"], drawn, strict=True):
            vx, vy = u["velocity"]["x"], u["velocity"]["y"]
            q = p["orientation"]
            if vx * vx + vy * vy < 1e-12:
                assert (q["z"], q["w"]) == (0.0, 1.0)
            else:
                assert math.isclose(math.atan2(q["z"], q["w"]) * 2, math.atan2(vy, vx))
    assert len(poses[2]["poses"]) == n - 1, "the diverged UAV is not drawn"
    assert poses[0]["timestamp"] == {"sec": 946684800, "nsec": 100_000_000}
    assert read_run(tmp_path / "run.mcap").positions.shape == (4, n, 3)


def test_a_small_swarm_keeps_a_pose_topic_per_uav(tmp_path: Path) -> None:
    n = POSE_TOPICS_MAX
    _record(tmp_path / "small.mcap", n, {"name": "small", "uavs": n})
    schemas, _ = _messages(tmp_path / "small.mcap")
    assert "/swarm/poses" not in schemas
    assert len([t for t in schemas if t.startswith("/uav/")]) == n
    _record(tmp_path / "forced.mcap", n + 1, {"name": "forced", "uavs": n + 1}, uav_poses=True)
    schemas, _ = _messages(tmp_path / "forced.mcap")
    assert "/swarm/poses" not in schemas and len([t for t in schemas if "/uav/" in t]) == n + 1
    _record(tmp_path / "none.mcap", n + 1, {"name": "none"}, uav_poses=False)
    schemas, _ = _messages(tmp_path / "none.mcap")
    assert not [t for t in schemas if "pose" in t]
