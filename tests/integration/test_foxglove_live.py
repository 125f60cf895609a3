"""The live Foxglove view, seen by a real WebSocket client speaking the Foxglove protocol.

``swarm sim --foxglove`` and ``swarm run --foxglove`` serve the channels of ``run.mcap``: the
client (``foxglove_client.listen``) reads the advertisements, subscribes to every channel,
and decodes every message against its advertised JSON Schema (and Foxglove's own message
types). Each per-loop channel must stream every loop from the moment the client subscribed
to the run's last loop: a channel that stops (or stalls) fails the test.

Processes run in their own sessions (``swarm_cli``) and are killed at teardown; every wait
is bounded.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import SwarmProcess
from foxglove_client import Session, listen
from mcap.reader import make_reader

pytestmark = pytest.mark.multiprocess

SwarmCli = Callable[..., SwarmProcess]
LOOP_NS = 100_000_000  # nav_planar_5: 10 Hz
PER_LOOP = ("/swarm/states", "/swarm/neighbours", "/swarm/radio")


def url_of(proc: SwarmProcess, timeout: float) -> str:
    """The ``ws://`` address the process printed at start."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = re.search(r"foxglove: live view on (ws://\S+)", proc.stderr())
        if m:
            return m.group(1)
        if proc.popen.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError(f"no live view address printed:\n{proc.stderr()[-2000:]}")


def assert_streams_every_loop(session: Session, topics: list[str], last_ns: int) -> None:
    """Every topic got every loop from its first message to ``last_ns``, in order."""
    for topic in topics:
        times = [m.log_time for m in session.on(topic)]
        first = session.messages[0].arrived if session.messages else None
        assert times, (
            f"{topic}: nothing arrived (advertised at {session.advertised_at.get(topic)}, first "
            f"message at {first}, {len(session.messages)} messages; server statuses "
            f"{session.statuses[:5]})"
        )
        assert times == sorted(times), f"{topic}: out of order"
        gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
        assert all(g == LOOP_NS for g in gaps), f"{topic}: gaps {sorted(set(gaps))[-3:]} ns"
        assert times[-1] == last_ns, f"{topic}: stopped {(last_ns - times[-1]) / 1e9:.1f} s early"


def test_sim_streams_the_recording_channels_paced(swarm_cli: SwarmCli, tmp_path: Path) -> None:
    out = tmp_path / "run"
    sim = swarm_cli(
        "sim", "nav_planar_5", "--duration", "10", "--quiet", "--out", str(out),
        "--foxglove", "127.0.0.1:0", "--speed", "2", name="sim",
    )  # fmt: skip
    session = listen(url_of(sim, timeout=30), duration_s=30)
    assert sim.wait(timeout=30) == 0, sim.stderr()
    assert session.closed, "the server must close when the run is over"
    assert session.server_info is not None and session.server_info["name"] == "swarmnet"

    # The same channels as run.mcap: topic, schema name and schema text.
    with (out / "run.mcap").open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        recorded = {
            c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].data)
            for c in summary.channels.values()
        }
        # Several messages of one topic may share a log time (the joined events at t = 0).
        file_messages: dict[tuple[str, int], list[bytes]] = {}
        for _, channel, message in reader.iter_messages():
            file_messages.setdefault((channel.topic, message.log_time), []).append(message.data)
    advertised = {
        c["topic"]: (c["schemaName"], c["schema"].encode()) for c in session.channels.values()
    }
    assert advertised == recorded
    # Every message streamed is the recorded one, byte for byte, at its log time.
    for m in session.messages:
        if m.topic not in ("/swarm/scene", "/swarm/scenario"):
            assert m.data in file_messages[(m.topic, m.log_time)], m.topic
    # Trees and goal reach a client that subscribed after they were written (latched).
    assert session.on("/swarm/scene") and session.on("/swarm/scenario")
    poses = sorted(t for t in session.topics() if t.startswith("/uav/"))
    assert poses == [f"/uav/{u}/pose" for u in range(5)]
    last_ns = max(t for _, t in file_messages)
    assert_streams_every_loop(session, [*PER_LOOP, *poses], last_ns)
    states = session.on("/swarm/states")
    # Of 100 loops (5 s of wall time): the client subscribed within 2.5 s, even on a busy
    # machine (at 4x with "> 80" it once subscribed too late under a parallel test run).
    assert len(states) > 50
    # Paced at 2x real time: the sim seconds streamed took half as many wall seconds.
    sim_s = (states[-1].log_time - states[0].log_time) / 1e9
    wall_s = states[-1].arrived - states[0].arrived
    assert 0.8 * sim_s / 2 < wall_s < 1.5 * sim_s / 2 + 0.5, (sim_s, wall_s)


def test_run_streams_every_loop_in_unix_time(swarm_cli: SwarmCli) -> None:
    """``swarm run --foxglove`` without --out: the recorder process serves the live view."""
    started = time.time()
    run = swarm_cli(
        "run", "nav_planar_5", "--duration", "6", "--headless", "--foxglove", "127.0.0.1:0",
        name="run",
    )  # fmt: skip
    session = listen(url_of(run, timeout=30), duration_s=90)
    assert run.wait(timeout=60) == 0, run.stderr()
    assert session.closed
    states = session.on("/swarm/states")
    assert states, run.stderr()[-2000:]
    # Realtime: log times are the Unix time of the loop (t = 0 at the radio's start tick).
    epoch_ns = states[-1].log_time - round(states[-1].message["t"] * 1e9)
    assert started * 1e9 < epoch_ns < time.time() * 1e9 - 6e9
    assert all(m.log_time == epoch_ns + round(m.message["t"] * 1e9) for m in states)
    poses = [f"/uav/{u}/pose" for u in range(5)]
    assert_streams_every_loop(session, [*PER_LOOP, *poses], epoch_ns + 60 * LOOP_NS)
    assert len(states) > 30  # of 60 loops
