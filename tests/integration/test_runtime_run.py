"""``swarm run`` and its processes for real: one OS process per UAV over Zenoh on loopback."""

from __future__ import annotations

import json
import signal
import threading
import time
from pathlib import Path

import pytest
from conftest import SwarmCli, SwarmRunner, pid_alive, run_credentials, run_swarm, wait_gone

from swarmnet.transport import keys
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, loopback_endpoint

pytestmark = pytest.mark.multiprocess


LINK = ("--connect", "--run", "--watch-pid")
"""How a process started by ``swarm run`` (or by compose) finds its run."""
HELP_OPTIONS = {
    "run": ("--clock", "--headless", "--out", "--routers", "--radio-shards"),
    "router": ("--listen", "--connect", "--name", "--watch-pid"),
    "radio": (*LINK, "--clock", "--rate", "--shard", "--shards"),
    "uav": (*LINK, "--id", "--clock"),
    "record": (*LINK, "--out", "--clock"),
    "clock": LINK,
}


@pytest.mark.parametrize("command", sorted(HELP_OPTIONS))
def test_every_process_command_has_help(command: str) -> None:
    proc = run_swarm(command, "--help", timeout=30)
    assert proc.returncode == 0, proc.stderr
    assert "usage: swarm " + command in proc.stdout
    missing = [o for o in HELP_OPTIONS[command] if o not in proc.stdout]
    assert missing == []
    # The launcher starts its own routers: it takes no --connect (a router's --connect names
    # the other routers of a mesh).
    assert ("--connect" in proc.stdout) == (command != "run")


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_uav_process_exits_within_a_second_on_a_stop_signal(
    swarm_cli: SwarmCli, signum: int, tmp_path: Path
) -> None:
    endpoint = loopback_endpoint(free_tcp_port())
    run = f"sig{signum}"
    creds = run_credentials(tmp_path / "credentials", run, range(5))
    secure = ["--credentials", str(creds.directory)]
    swarm_cli("router", "--listen", endpoint, *secure, name="router")
    uav = swarm_cli(
        "uav", "nav_planar_5", "--id", "1", "--connect", endpoint, "--run", run, *secure,
        name="uav",
    )  # fmt: skip
    # Our own session only after every spawn (never fork after a session is open).
    up, gone = threading.Event(), threading.Event()
    monitor = creds.identity("monitor").client_config()
    with ZenohBus(connect=[endpoint], open_timeout_s=10.0, extra=monitor) as bus:
        bus.subscribe_alive(keys.alive(run, 1), lambda _k: up.set(), lambda _k: gone.set())
        assert up.wait(30), uav.stderr()
        t0 = time.monotonic()
        uav.signal(signum)
        code = uav.wait(timeout=5)
        elapsed = time.monotonic() - t0
        assert gone.wait(2), "the UAV's session (and token) must be closed on exit"
    assert code == 0, uav.stderr()
    assert elapsed < 1.0, f"took {elapsed:.2f} s"


@pytest.mark.slow
def test_realtime_nav_planar_5_reaches_the_goal_one_process_per_uav(
    swarm_out: SwarmRunner,
) -> None:
    started = time.time()
    launcher = swarm_out(
        "run", "worlds/nav_planar_5.toml", "--clock", "realtime", "--headless",
        "--duration", "45",
    ).finish(150)  # fmt: skip
    metrics, runtime = launcher.metrics(), launcher.runtime()
    assert metrics["clock"] == "realtime"
    assert metrics["collisions"] == 0
    assert metrics["goal"]["reached"] == 5
    assert metrics["goal"]["distance_spread_m"] < 1.0
    assert metrics["timing"]["loop_overrun_ratio"] < 0.01
    assert metrics["timing"]["odom_age_p99_ms"] is not None
    # Every UAV reported its own pid: five distinct processes, none of them the launcher.
    uav_pids = {int(uid): pid for uid, pid in runtime["uav_pids"].items()}
    assert sorted(uav_pids) == [0, 1, 2, 3, 4]
    assert len(set(uav_pids.values())) == 5
    assert launcher.pid not in uav_pids.values()
    for uid, pid in uav_pids.items():
        assert runtime["processes"][f"uav{uid}"]["pid"] == pid
    assert runtime["lost"] == []
    # Afterwards nothing of the run remains.
    all_pids = [p["pid"] for p in runtime["processes"].values()]
    assert wait_gone(all_pids, 3.0) == []
    assert not pid_alive(launcher.pid)
    # The recording has every loop of every UAV.
    recorded = launcher.recording()
    assert recorded.positions.shape == (450, 5, 3)
    # ... with the radio's counters (about once a second) and whom each UAV heard each loop.
    assert len(recorded.radio_stats) >= 30 and recorded.radio_stats[-1][1]["sent"] > 0
    assert recorded.heard is not None
    heard = sum(len(ids) for loop in recorded.heard for ids in loop.values())
    assert 0.9 * 450 * 20 < heard <= 450 * 20  # ideal channel: nearly everyone, every loop
    # ... in Unix time: t = 0 is the radio's start tick, between launch and the end.
    base, epoch_ns, log_minus_t = _recorded_times(launcher.out / "run.mcap")
    assert base == "realtime"
    assert started * 1e9 < epoch_ns < time.time() * 1e9 - 45e9
    assert log_minus_t == {epoch_ns}


def _recorded_times(path: Path) -> tuple[str, int, set[int]]:
    """(time base, epoch_ns, {log_time - t} over every /swarm/states message) of a recording."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}["swarmnet"]
        offsets = set()
        for _, _, message in reader.iter_messages(topics=["/swarm/states"]):
            t = json.loads(message.data)["t"]
            assert message.publish_time == message.log_time
            offsets.add(message.log_time - round(t * 1e9))
    return meta["time"], int(meta["epoch_ns"]), offsets


@pytest.mark.slow
@pytest.mark.parametrize(
    ("scenario", "duration"), [("nav_3d_5", "60"), ("forest_goal_planar", "60")]
)
def test_lockstep_run_is_bit_identical_to_sim(
    swarm_out: SwarmRunner, scenario: str, duration: str
) -> None:
    flight = (scenario, "--fidelity", "multirotor", "--duration", duration)
    launcher = swarm_out("run", *flight, "--clock", "lockstep", "--headless", name="run")
    code = launcher.wait(timeout=200)
    sim = swarm_out("sim", *flight, "--quiet", name="sim").finish(120).metrics()
    assert code == (1 if sim["collisions"] or sim["obstacle_penetrations"] else 0), (
        launcher.stderr()
    )
    run = launcher.metrics()
    assert run["clock"] == "lockstep" and run["fidelity"] == "multirotor"
    assert run["loops"] == sim["loops"]
    assert run["trajectory_sha256"] == sim["trajectory_sha256"]
    assert run["radio"] == sim["radio"]
    assert run["collisions"] == sim["collisions"]
    assert launcher.runtime()["missing_samples"] == 0
    from swarmnet.record import SIM_EPOCH_NS

    times = _recorded_times(launcher.out / "run.mcap")
    assert times == ("lockstep", SIM_EPOCH_NS, {SIM_EPOCH_NS})
