"""``swarm clock``: lockstep without the launcher, as docker compose runs it.

Every process is started on its own, with the commands of the services ``swarm compose
--clock lockstep`` writes (no Docker engine here: the containers' commands run as local
processes); the recording must be bit-identical to ``swarm sim``'s, and a frozen UAV must be
dropped without stalling the others.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SwarmCli, SwarmProcess, run_swarm

from cli import compose
from cli.compose import ComposeSpec
from swarmnet.record import read_run
from swarmnet.transport.zenoh import free_tcp_port

pytestmark = pytest.mark.multiprocess

WORLD = ROOT / "worlds" / "nav_planar_5.toml"
DURATION = "8"


def _start(swarm_cli: SwarmCli, out: Path, run: str) -> tuple[list[SwarmProcess], SwarmProcess]:
    """Start the services ``swarm compose --clock lockstep`` writes, as local processes.

    The commands are the generator's own (``cli.compose.commands``), with the container
    paths and the router's address swapped for local ones, plus a shorter ``--duration``.
    """
    spec = ComposeSpec(WORLD, (0, 1, 2, 3, 4), run, clock="lockstep")
    # Mutual TLS on loopback, with the certificates `swarm compose` generates.
    endpoint = f"tls/127.0.0.1:{free_tcp_port()}"
    local = {
        compose.ROUTER_ENDPOINT: endpoint,
        compose.ROUTER_LISTEN: endpoint,
        spec.container_scenario: str(WORLD),
        compose.DATA_DIR: str(out),
    }
    procs: dict[str, SwarmProcess] = {}
    # The run's credentials as `swarm compose` writes them; /run/secrets is this folder here.
    secrets = compose.write_secrets(out.parent / "secrets", run, spec.uav_ids).directory
    for name, argv in compose.commands(spec).items():
        if name == "dash":
            continue
        args = [_local_secret(local.get(a, a), secrets) for a in argv]
        if name != "router":
            args += ["--duration", DURATION]
        procs[name] = swarm_cli(*args, name=name)
    return [procs[f"uav{k}"] for k in range(5)], procs["clock"]


def _local_secret(arg: str, secrets: Path) -> str:
    if arg == compose.CONTAINER_SECRETS or arg.startswith(compose.CONTAINER_SECRETS + "/"):
        return str(secrets) + arg[len(compose.CONTAINER_SECRETS) :]
    return arg


def _sim(tmp_path: Path) -> Path:
    out = tmp_path / "sim"
    sim = run_swarm("sim", str(WORLD), "--duration", DURATION, "--quiet", "--out", str(out))
    assert sim.returncode == 0, sim.stderr
    return out / "run.mcap"


def test_the_lockstep_compose_services_record_what_swarm_sim_computes(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    uavs, clock = _start(swarm_cli, out, "clk")
    assert clock.wait(timeout=120) == 0, clock.stderr()
    for k, uav in enumerate(uavs):
        assert uav.wait(timeout=30) == 0, f"uav{k}: {uav.stderr()}"
    expected = read_run(_sim(tmp_path))
    deadline = time.monotonic() + 30
    while True:  # the recorder closes the file once it has every loop
        got = read_run(out / "run.mcap") if (out / "run.mcap").exists() else None
        if got is not None and len(got.loops) == len(expected.loops):
            break
        assert time.monotonic() < deadline, "the recorder never wrote every loop"
        time.sleep(0.5)
    assert np.array_equal(got.positions, expected.positions)
    assert np.array_equal(got.velocities, expected.velocities)


@pytest.mark.slow
def test_a_frozen_uav_is_dropped_and_the_rest_finish(swarm_cli: SwarmCli, tmp_path: Path) -> None:
    out = tmp_path / "run"
    uavs, clock = _start(swarm_cli, out, "clkfreeze")
    deadline = time.monotonic() + 60
    while not (out / "run.mcap").exists() or len(read_run(out / "run.mcap").loops) < 10:
        assert time.monotonic() < deadline, f"no progress: {clock.stderr()}"
        time.sleep(0.2)
    uavs[3].signal(signal.SIGSTOP)
    try:
        assert clock.wait(timeout=120) == 0, clock.stderr()
        for k in (0, 1, 2, 4):
            assert uavs[k].wait(timeout=30) == 0, f"uav{k}: {uavs[k].stderr()}"
    finally:
        uavs[3].signal(signal.SIGCONT)
    # Woken up, it sees it is no longer in the tick's live list and leaves (exit code 3).
    assert uavs[3].wait(timeout=30) == 3, uavs[3].stderr()
    assert "UAV 3 dropped" in clock.stderr()
    deadline = time.monotonic() + 30
    while True:
        data = read_run(out / "run.mcap")
        dropped = [e for e in data.events if e["kind"] == "dropped"]
        if dropped and len(data.loops) == 80:
            break
        assert time.monotonic() < deadline, f"events {data.events[-5:]}, {len(data.loops)} loops"
        time.sleep(0.5)
    # Only the frozen one: the UAVs that acked the last tick and left are not dropped.
    assert [e["uav_id"] for e in dropped] == [3], dropped
    assert np.isnan(data.positions[-1, 3]).all() and not np.isnan(data.positions[-1, 0]).any()
