"""A router mesh keeps the run's gate (zenoh 1.10.2, Python routers on loopback).

Two routers opened as ``swarm router --credentials DIR --name router<h> --connect ...`` opens
them, with the secrets ``swarm compose --hosts 2`` writes for each host (mutual TLS, usrpwd,
access control): a UAV on host 1 reaches the radio on host 0 and the radio's batches reach it
back, while its puts on another UAV's key are refused by its own router. The same two routers
with the router subjects removed from the policy (the test double) pass nothing between them:
that is what shows the router identities are what carries the traffic.
"""

from __future__ import annotations

import json
import threading
import time
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import pytest

from cli.compose import SECRETS_DIR
from cli.compose_hosts import HOST_DIR
from cli.main import main
from swarmnet.runtime.credentials import load_identity, router_files
from swarmnet.transport.security import router_config
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port

pytestmark = pytest.mark.multiprocess

RUN = "nav_3d_5"
SETTLE_S = 1.0


def _fly(out: Path, *, routers_in_policy: bool) -> tuple[set[str], int]:
    """(keys the radio on host 0 heard, batches UAV 1 on host 1 got back)."""
    ports = [free_tcp_port(), free_tcp_port()]
    heard: set[str] = set()
    back: list[str] = []
    lock = threading.Lock()

    def on_frame(key: str, _payload: bytes) -> None:
        with lock:
            heard.add(key)

    with ExitStack() as stack:
        for h in range(2):
            secrets = out / HOST_DIR.format(h=h) / SECRETS_DIR
            users, policy, tls = router_files(secrets)
            if not routers_in_policy:
                policy = _without_routers(policy)
            extra = router_config(str(users), policy, tls)
            extra.update(load_identity(secrets / f"router{h}.json").client_config())
            stack.enter_context(
                ZenohBus(
                    mode="router",
                    listen=[f"tls/127.0.0.1:{ports[h]}"],
                    connect=[f"tls/localhost:{ports[1 - h]}"],
                    extra=extra,
                )
            )
        time.sleep(SETTLE_S)  # the routers connect to each other

        def client(h: int, identity: str) -> ZenohBus:
            secrets = out / HOST_DIR.format(h=h) / SECRETS_DIR
            extra = load_identity(secrets / identity).client_config()
            bus = ZenohBus(connect=[f"tls/localhost:{ports[h]}"], extra=extra, open_timeout_s=5)
            return stack.enter_context(bus)

        radio, uav = client(0, "radio.json"), client(1, "uav1.json")
        radio.subscribe(f"swarm/{RUN}/uav$*/tx/odom", on_frame)
        uav.subscribe(f"swarm/{RUN}/uav1/rx", lambda k, _p: back.append(k))
        time.sleep(SETTLE_S)
        for _ in range(10):
            uav.put(f"swarm/{RUN}/uav1/tx/odom", b"x")
            uav.put(f"swarm/{RUN}/uav4/tx/odom", b"spoofed")  # UAV 4 is on host 1 too
            radio.put(f"swarm/{RUN}/uav1/rx", b"z")
            time.sleep(0.05)
        time.sleep(SETTLE_S)
    return heard, len(back)


def _without_routers(policy: Any) -> Any:
    policy = json.loads(json.dumps(policy))
    routers = {s["id"] for s in policy["subjects"] if s["id"].startswith("router")}
    policy["subjects"] = [s for s in policy["subjects"] if s["id"] not in routers]
    policy["policies"] = [p for p in policy["policies"] if not set(p["subjects"]) & routers]
    return policy


def test_a_two_host_mesh_carries_the_run_and_keeps_its_gate(tmp_path: Path) -> None:
    assert main(["compose", RUN, "--hosts", "2", "--out", str(tmp_path)]) == 0
    heard, back = _fly(tmp_path, routers_in_policy=True)
    assert heard == {f"swarm/{RUN}/uav1/tx/odom"}  # across the mesh; the spoofed key refused
    assert back == 10
    # The test double: no router subjects, nothing crosses between the routers.
    heard, back = _fly(tmp_path, routers_in_policy=False)
    assert heard == set() and back == 0
