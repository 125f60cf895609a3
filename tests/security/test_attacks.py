"""Issue 11's attacks replayed against real runs (``swarm run``, 5 UAV processes).

A raw zenoh client attacks while the swarm flies: without credentials it gets no session;
with a copy of UAV 3's credentials it gets no session while UAV 3 is connected, and a session
under another id that may do nothing. In lockstep the trajectory then equals ``swarm sim``'s bit
for bit, nothing was refused anywhere (nothing arrived) and the verdict saw no forged truth.
With security off (``swarm run --insecure``, the test double) the same attacks reach their
targets: the tests can fail. And a UAV that *is* compromised (its process replaced by the
attacker, with its real identity) can only lie about itself: the others refuse and count.
"""

from __future__ import annotations

import subprocess
import time
from typing import Any

import pytest
import zenoh
from attacker import ATTACKS, jumping_frames, open_raw, pin_uav3, run_all
from conftest import SwarmOutputs, SwarmProcess, SwarmRunner

from swarmnet.runtime.credentials import find_identity, run_dir
from swarmnet.transport import keys
from swarmnet.transport.messages import TruthState
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus

pytestmark = pytest.mark.multiprocess

DURATION = "10"


class Watch:
    """The test's own view of the run (as its monitor): UAV 1's position, every health seen."""

    def __init__(self) -> None:
        self.near = (0.0, 0.0, 5.0)
        self.t = 0.0
        self.health: dict[int, set[str]] = {}
        self.rejects = RejectCounter()

    def __call__(self, key: str, payload: bytes) -> None:
        truth = self.rejects.decode(key, payload, TruthState)
        if truth is None:
            return
        self.health.setdefault(truth.uav_id, set()).add(truth.health or "")
        if truth.uav_id == 1:
            self.near, self.t = truth.position, truth.stamp


def _monitor(run: str, endpoint: str, watch: Watch, secure: bool) -> ZenohBus:
    extra = find_identity(run, "monitor", None).client_config() if secure else {}
    bus = ZenohBus(connect=[endpoint], open_timeout_s=30.0, extra=extra)
    bus.subscribe(keys.all_truth(run), watch)
    return bus


def _attack_until_done(session: Any, run: str, watch: Watch, launcher: SwarmProcess) -> int:
    """Every attack once, then the light ones again and again until the run is over (the two
    floods, megabytes each, once: they load the router of a shared machine, not the test).

    Returns how many rounds began while the swarm flew: on a quiet machine a 10 s lockstep run
    can end during the first round, the floods included, so one round is the floor."""
    if launcher.popen.poll() is not None:
        return 0
    run_all(session, run, watch.t, watch.near)
    rounds = 1
    light = [a for name, a in ATTACKS.items() if name not in ("blind_uav2", "flood_uav7")]
    while launcher.popen.poll() is None:
        for attack in light:
            attack(session, run, watch.t, watch.near)
        rounds += 1
        time.sleep(0.1)
    return rounds


def _sim_sha(swarm_out: SwarmRunner) -> str:
    sim = swarm_out("sim", "nav_3d_5", "--duration", DURATION, "--quiet", name="sim")
    sha: str = sim.finish(120).metrics()["trajectory_sha256"]
    return sha


def _lockstep(swarm_out: SwarmRunner, run: str, *extra: str) -> SwarmOutputs:
    return swarm_out(
        "run", "nav_3d_5", "--clock", "lockstep", "--headless", "--duration", DURATION,
        "--run-id", run, *extra,
    )  # fmt: skip


def test_lockstep_run_under_attack_is_untouched(swarm_out: SwarmRunner) -> None:
    run = "atk-ls"
    launcher = _lockstep(swarm_out, run)
    endpoint = launcher.process.router_endpoint()
    # Without credentials: no session at all.
    deadline = time.monotonic() + 30
    while not (run_dir(run) / "uav3.json").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        open_raw(endpoint)
    watch = Watch()
    monitor = _monitor(run, endpoint, watch, secure=True)
    try:
        uav3 = find_identity(run, "uav3", None).client_config()  # a leaked copy
        # Wait for UAV 3 to fly: then a session with its id is refused ...
        while 3 not in watch.health and launcher.process.popen.poll() is None:
            time.sleep(0.02)
        with pytest.raises(zenoh.ZError, match="Unable to connect"):
            open_raw(endpoint, uav3)
        # ... and one under another id gets a session that may do nothing.
        attacker = open_raw(endpoint, {k: v for k, v in uav3.items() if k != "id"})
        try:
            rounds = _attack_until_done(attacker, run, watch, launcher.process)
        finally:
            attacker.close()
    finally:
        monitor.close()
    launcher.finish(120)
    assert rounds >= 1, "the attack ran while the swarm flew"
    metrics, runtime = launcher.metrics(), launcher.runtime()
    assert metrics["trajectory_sha256"] == _sim_sha(swarm_out)
    assert metrics["collisions"] == 0 and metrics["security"]["truth_conflicts"] == 0
    assert metrics["radio"]["rejected"] == 0, "nothing forged even reached the radio"
    assert runtime["uav_rejected"] == {str(k): 0 for k in range(5)}
    assert runtime["rejected"] == {} and runtime["lost"] == []


def test_with_security_off_the_same_attacks_reach_their_targets(swarm_out: SwarmRunner) -> None:
    """The test double: ``--insecure``. The forged truth reaches the verdict, the forged
    frames reach the radio and the UAVs: the checks above can fail."""
    run = "atk-open"
    launcher = _lockstep(swarm_out, run, "--insecure")
    endpoint = launcher.process.router_endpoint()
    watch = Watch()
    monitor = _monitor(run, endpoint, watch, secure=False)
    try:
        attacker = open_raw(endpoint)  # no credentials needed
        try:
            _attack_until_done(attacker, run, watch, launcher.process)
        finally:
            attacker.close()
    finally:
        monitor.close()
    launcher.wait(timeout=120)
    metrics, runtime = launcher.metrics(), launcher.runtime()
    assert metrics["security"] == {
        "authentication": False, "access_control": False,
        "truth_conflicts": metrics["security"]["truth_conflicts"],
    }  # fmt: skip
    assert metrics["security"]["truth_conflicts"] > 0 or metrics["collisions"] > 0
    assert metrics["radio"]["rejected"] > 0, "garbage and wrong senders reached the radio"
    assert sum(runtime["uav_rejected"].values()) > 0, "forged deliveries reached the UAVs"


def test_a_compromised_uav_can_only_lie_about_itself(swarm_out: SwarmRunner) -> None:
    """UAV 3's process is replaced by the attacker, with UAV 3's real identity: its frames
    (stamp 1e10, seq jumps of 10^6) pass the router, and every other UAV refuses and counts
    them, reports ``rejecting``, and flies on."""
    run = "atk-uav3"
    launcher = swarm_out("run", "nav_3d_5", "--headless", "--duration", "8", "--run-id", run)
    endpoint = launcher.process.router_endpoint()
    watch = Watch()
    monitor = _monitor(run, endpoint, watch, secure=True)
    try:
        while 3 not in watch.health and launcher.process.popen.poll() is None:
            time.sleep(0.02)
        uav3 = find_identity(run, "uav3", None).client_config()
        pid = launcher.process.uav_pid(3)
        subprocess.run(["kill", "-KILL", str(pid)], check=True, timeout=10)
        attacker = None
        deadline = time.monotonic() + 10
        while attacker is None:  # its session is gone once the router saw the link close
            try:
                attacker = open_raw(endpoint, uav3)
            except zenoh.ZError:
                assert time.monotonic() < deadline
                time.sleep(0.05)
        try:
            stop = time.monotonic() + 3.0
            while time.monotonic() < stop:
                pin_uav3(attacker, run, watch.t, watch.near)
                jumping_frames(attacker, run, watch.t, watch.near)
                time.sleep(0.1)
        finally:
            attacker.close()
    finally:
        monitor.close()
    launcher.wait(timeout=60)
    runtime = launcher.runtime()
    assert runtime["lost"] == [3]
    refused = {int(k): v for k, v in runtime["uav_rejected"].items() if k != "3"}
    assert all(n > 0 for n in refused.values()), refused
    assert all("rejecting" in watch.health[k] for k in (0, 1, 2, 4)), watch.health
    assert launcher.metrics()["collisions"] == 0
