"""The router's gate, attacked from a raw zenoh client (zenoh 1.10.2, a Python router).

The router is what ``swarm router --credentials DIR`` opens (``router_config`` of the run's
dictionary and policy); the victims are ``ZenohBus`` sessions with their own identities; the
attacker is a plain ``zenoh.open`` session, once without credentials and once with UAV 3's.
The same attack against a router with the policy switched off (a test double) reaches every
target: that is what shows these tests can fail.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import zenoh
from attacker import open_raw

from swarmnet.runtime.credentials import RunCredentials, create_run_credentials, router_files
from swarmnet.transport import keys
from swarmnet.transport.security import fault_ctl, router_config
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, loopback_endpoint

pytestmark = pytest.mark.multiprocess

RUN = "acl"
UAVS = range(5)
SETTLE_S = 0.5
"""Long enough for declarations to reach the router and puts to come back (loopback)."""


@dataclass
class Heard:
    """Every key a watcher received (thread-safe enough for a set of strings)."""

    samples: set[tuple[str, bytes]] = field(default_factory=set)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def __call__(self, key: str, payload: bytes) -> None:
        with self.lock:
            self.samples.add((key, payload))

    @property
    def keys(self) -> set[str]:
        with self.lock:
            return {k for k, _ in self.samples}


@dataclass
class Stage:
    endpoint: str
    creds: RunCredentials
    heard: Heard
    """What the run's legitimate receivers got: the radio, UAV 0 and UAV 1, a monitor."""


@contextmanager
def stage(tmp_path: Path, *, policy_on: bool = True) -> Iterator[Stage]:
    """A router of run ``RUN`` and its legitimate receivers, each with its own identity."""
    creds = create_run_credentials(tmp_path / "credentials", RUN, UAVS)
    users, policy, _ = router_files(creds.directory)
    if not policy_on:  # the test double: same router, access control off
        policy = {**policy, "enabled": False}
    endpoint = loopback_endpoint(free_tcp_port())
    heard = Heard()
    with ExitStack() as stack:
        stack.enter_context(
            ZenohBus(mode="router", listen=[endpoint], extra=router_config(str(users), policy))
        )

        def session(user: str) -> ZenohBus:
            extra = creds.identity(user).client_config()
            return stack.enter_context(ZenohBus(connect=[endpoint], extra=extra))

        radio = session("radio")
        radio.subscribe(keys.all_tx_odom(RUN), heard)
        radio.subscribe(keys.radio_ctl(RUN), heard)
        for uav in (0, 1):
            session(f"uav{uav}").subscribe(keys.rx(RUN, uav), heard)
        session("clock").subscribe(f"{keys.ROOT}/{RUN}/**", heard)
        time.sleep(SETTLE_S)
        yield Stage(endpoint, creds, heard)


# Every key UAV 3 has no business putting on, and the one it has.
FORGED = [
    keys.tx_odom(RUN, 1),  # spoofed odometry as UAV 1
    keys.tx_odom(RUN, 7),  # a UAV that does not exist
    keys.rx(RUN, 0),  # a forged radio delivery
    keys.truth(RUN, 0),  # forged truth (the verdict)
    keys.radio_ctl(RUN),  # commanding the radio
    fault_ctl(RUN),
    keys.clock(RUN),
    keys.events(RUN),
    keys.radio_stats(RUN),
]
OWN = keys.tx_odom(RUN, 3)


def attack(session: Any) -> None:
    for key in [*FORGED, OWN]:
        for _ in range(5):  # more than one: a publisher's first put takes another path
            session.put(key, b"forged")
    time.sleep(SETTLE_S)


def test_a_session_without_valid_credentials_is_refused(tmp_path: Path) -> None:
    with stage(tmp_path) as s:
        uav3 = s.creds.identity("uav3")
        wrong = {**uav3.client_config(), "transport/auth/usrpwd/password": '"guess"'}
        for config in (None, wrong):
            t0 = time.monotonic()
            with pytest.raises(zenoh.ZError, match="Unable to connect"):
                open_raw(s.endpoint, config)
            assert time.monotonic() - t0 < 10.0


def test_uav3s_credentials_put_only_uav3s_keys(tmp_path: Path) -> None:
    with stage(tmp_path) as s:
        attacker = open_raw(s.endpoint, s.creds.identity("uav3").client_config())
        try:
            attack(attacker)
        finally:
            attacker.close()
        assert s.heard.keys == {OWN}, "only UAV 3's own broadcast may reach anyone"


def test_the_attack_reaches_every_target_with_the_policy_off(tmp_path: Path) -> None:
    """The test double: the same router without access control. The suite can fail."""
    with stage(tmp_path, policy_on=False) as s:
        attacker = open_raw(s.endpoint, s.creds.identity("uav3").client_config())
        try:
            attack(attacker)
        finally:
            attacker.close()
        assert s.heard.keys == {*FORGED, OWN}


def test_a_copy_of_uav3s_password_is_refused_or_powerless(tmp_path: Path) -> None:
    with stage(tmp_path) as s:
        uav3 = s.creds.identity("uav3")
        with ZenohBus(connect=[s.endpoint], extra=uav3.client_config()) as real:
            # The same id while the real UAV 3 is connected: the router refuses the session.
            with pytest.raises(zenoh.ZError, match="Unable to connect"):
                open_raw(s.endpoint, uav3.client_config())
            # Another id: a session, but it matches no subject, and default deny holds.
            other = {k: v for k, v in uav3.client_config().items() if k != "id"}
            attacker = open_raw(s.endpoint, other)
            try:
                attack(attacker)
            finally:
                attacker.close()
            assert s.heard.keys == set()
            real.put(OWN, b"real")
            time.sleep(SETTLE_S)
            assert s.heard.keys == {OWN}, "the real UAV 3 is untouched"


def test_liveliness_tokens_and_read_only_users(tmp_path: Path) -> None:
    with stage(tmp_path) as s:
        seen: set[str] = set()
        watcher = ZenohBus(connect=[s.endpoint], extra=s.creds.identity("monitor").client_config())
        try:
            watcher.subscribe_alive(
                f"{keys.ALIVE_ROOT}/{RUN}/**", seen.add, lambda _k: None, history=True
            )
            uav3 = open_raw(s.endpoint, s.creds.identity("uav3").client_config())
            try:
                tokens = [
                    uav3.liveliness().declare_token(keys.alive(RUN, 3)),
                    uav3.liveliness().declare_token(keys.alive(RUN, 0)),  # posing as UAV 0
                    uav3.liveliness().declare_token(keys.service_alive(RUN, "radio")),
                ]
                time.sleep(SETTLE_S)
                assert seen == {keys.alive(RUN, 3)}
                for t in tokens:
                    t.undeclare()
            finally:
                uav3.close()
            # The monitor (swarm dash) only reads: none of its puts reaches anyone.
            for key in FORGED:
                for _ in range(5):
                    watcher.put(key, b"from the dashboard")
            time.sleep(SETTLE_S)
            assert s.heard.keys == set()
        finally:
            watcher.close()


def test_only_the_controller_commands_the_radio(tmp_path: Path) -> None:
    with stage(tmp_path) as s:
        for user in ("controller", "recorder", "monitor", "uav2"):  # (not yet connected)
            session = open_raw(s.endpoint, s.creds.identity(user).client_config())
            try:
                for _ in range(5):
                    session.put(keys.radio_ctl(RUN), user.encode())
                time.sleep(SETTLE_S)
            finally:
                session.close()
        assert {p for _, p in s.heard.samples} == {b"controller"}
