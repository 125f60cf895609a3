"""The scale-out layout of ``swarm run`` (``docs/scale-out.md``): router mesh, radio shards.

In process and fast: which router each process is a client of and what command line it gets,
that K sharded relays deliver exactly what one relay delivers (batch by batch, time by time,
through a lossy, delaying, duplicating channel), how the shards' counters add up, and the
credentials a mesh and a sharded radio need.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from swarmnet.core.types import Odometry
from swarmnet.faults import FaultSpec
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import BurstParams, DelayParams, LossParams, QueueParams, RadioParams
from swarmnet.radio.relay import RadioRelay
from swarmnet.runtime.credentials import RunSecurity, create_run_credentials, load_identity
from swarmnet.runtime.layout import LaunchOptions, RunLayout, check_layout
from swarmnet.runtime.radio_config import shard_share, shard_token
from swarmnet.runtime.radio_totals import RadioTotals
from swarmnet.transport import keys
from swarmnet.transport.codec import decode, encode
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RadioStats, RxBatch, TxFrame
from swarmnet.transport.security import access_policy, router_users, user_rules, users_of

RUN = "so1"


def _layout(routers: int, shards: int, uavs: int = 7, *, out: Path | None = None) -> RunLayout:
    options = LaunchOptions(("w.toml",), routers=routers, radio_shards=shards, out=out)
    endpoints = tuple(f"tcp/127.0.0.1:{7000 + r}" for r in range(routers))
    return RunLayout(RUN, tuple(range(uavs)), endpoints, options, RunSecurity(None), 4242)


def _opt(args: list[str], name: str) -> list[str]:
    return [args[i + 1] for i, a in enumerate(args) if a == name]


# ----------------------------------------------------------------------------- layout


def test_one_router_one_radio_is_the_old_layout() -> None:
    layout = _layout(1, 1)
    assert layout.router_names == ("router",) and layout.radio_names == ("radio",)
    router = layout.service_args("router")
    assert _opt(router, "--listen") == ["tcp/127.0.0.1:7000"] and _opt(router, "--connect") == []
    radio = layout.service_args("radio")
    assert "--shard" not in radio and _opt(radio, "--connect") == ["tcp/127.0.0.1:7000"]
    assert _opt(layout.uav_args(6), "--connect") == ["tcp/127.0.0.1:7000"]


def test_a_mesh_connects_every_router_to_every_other_and_spreads_the_uavs() -> None:
    layout = _layout(3, 2)
    assert layout.router_names == ("router0", "router1", "router2")
    for r, name in enumerate(layout.router_names):
        args = layout.service_args(name)
        assert _opt(args, "--listen") == [layout.endpoints[r]]
        assert sorted(_opt(args, "--connect")) == sorted(
            set(layout.endpoints) - {layout.endpoints[r]}
        )
        assert "--insecure" in args and "--name" not in args
    # Round-robin: UAV i on router i mod 3.
    assert [_opt(layout.uav_args(u), "--connect")[0] for u in range(7)] == [
        layout.endpoints[u % 3] for u in range(7)
    ]
    # Shard k on router k mod R; the recorder (and the launcher) on router 0.
    assert _opt(layout.service_args("radio1"), "--connect") == [layout.endpoints[1]]
    assert layout.service_endpoint("record") == layout.endpoints[0]


def test_each_router_of_a_secure_mesh_presents_its_own_identity(tmp_path: Path) -> None:
    creds = create_run_credentials(tmp_path / "c", RUN, range(7), routers=2, radio_shards=2)
    options = LaunchOptions(("w.toml",), routers=2, radio_shards=2)
    endpoints = ("tcp/127.0.0.1:7000", "tcp/127.0.0.1:7001")
    layout = RunLayout(RUN, tuple(range(7)), endpoints, options, RunSecurity(creds), 4242)
    assert _opt(layout.service_args("router1"), "--name") == ["router1"]
    assert _opt(layout.service_args("router1"), "--credentials") == [str(creds.directory)]
    # Each shard its own Zenoh id: a router refuses a second session under a connected one.
    assert _opt(layout.service_args("radio0"), "--credentials") == [
        str(creds.identity_path("radio"))
    ]
    assert _opt(layout.service_args("radio1"), "--credentials") == [
        str(creds.identity_path("radio", 1))
    ]


def test_shard_zero_starts_the_run_once_the_other_shards_and_the_recorder_are_up(
    tmp_path: Path,
) -> None:
    layout = _layout(2, 3, out=tmp_path)
    first = layout.service_args("radio0")
    assert _opt(first, "--shard") == ["0"] and _opt(first, "--shards") == ["3"]
    assert _opt(first, "--await-service") == ["radio1", "radio2", "record"]
    assert _opt(layout.service_args("radio2"), "--await-service") == []
    # A restarted shard is handed the run's epoch and waits for nobody.
    again = layout.service_args("radio1", epoch=1.5e9)
    assert _opt(again, "--epoch") == [repr(1.5e9)] and _opt(again, "--await-service") == []


@pytest.mark.parametrize(
    ("routers", "shards", "option"),
    [(0, 1, "--routers"), (1, 0, "--radio-shards"), (1, 8, "--radio-shards"), (9, 1, "--routers")],
)
def test_impossible_layouts_name_their_option(routers: int, shards: int, option: str) -> None:
    with pytest.raises(ValueError, match=f"^{option}: "):
        check_layout(routers, shards, 7)


def test_shares_partition_the_receivers() -> None:
    ids = (0, 3, 4, 9, 12)
    shares = [shard_share(ids, k, 2) for k in range(2)]
    assert shares == [frozenset({0, 4, 12}), frozenset({3, 9})]
    assert shard_share(ids, 0, 1) == frozenset(ids)
    assert [shard_token(k, 2) for k in range(2)] == ["radio0", "radio1"]
    assert shard_token(0, 1) == "radio"


# ----------------------------------------------------------------------------- shards decide alike


def _channel() -> RadioChannel:
    params = RadioParams(
        range_m=40.0,
        duplicate_p=0.2,
        loss=LossParams(iid_p=0.2),
        burst=BurstParams(bad_fraction=0.2),
        delay=DelayParams(base_s=0.03, jitter="uniform", jitter_s=0.02, fifo=True),
        queue=QueueParams(bitrate_bps=200_000.0, message_bytes=200, capacity=4),
    )
    return RadioChannel(params, seed=5)


Received = dict[int, list[tuple[int, float, tuple[tuple[int, int], ...], tuple[float, ...]]]]


def _fly(shards: int, send_ahead: bool) -> tuple[Received, dict[str, int]]:
    """8 UAVs on a line (some out of range of each other) for 2 s of 10 Hz frames; a relay
    per shard on one bus, ticking at 100 Hz. Every batch each receiver got, and the counters."""
    bus = MemoryBus()
    uavs = list(range(8))
    relays = [
        RadioRelay(
            bus,
            _channel(),
            RUN,
            send_ahead=send_ahead,
            receivers=shard_share(tuple(uavs), k, shards) if shards > 1 else None,
        )  # fmt: skip
        for k in range(shards)
    ]
    for relay in relays:
        relay.start()
    got: Received = {u: [] for u in uavs}

    def on_rx(uid: int, payload: bytes) -> None:
        b = decode(payload, RxBatch)
        got[uid].append((b.seq, b.stamp, tuple((o.uav_id, o.seq) for o in b.odometry), b.due))

    for u in uavs:
        bus.subscribe(keys.rx(RUN, u), lambda _k, p, u=u: on_rx(u, p))  # type: ignore[misc]
    for tick in range(200):
        t = tick / 100
        if tick % 10 == 0:
            for u in uavs:
                odom = Odometry(u, tick // 10, t, (12.0 * u, 0.0, 5.0 + 0.1 * tick), (0.0,) * 3)
                bus.put(keys.tx_odom(RUN, u), encode(TxFrame(odom, odom.position)))
        for relay in relays:
            relay.tick(t + 0.005, always_deliver=[u for u in uavs if tick % 25 == 0])
    counters: dict[str, int] = {}
    for relay in relays:
        for name, n in relay.channel.counters.items():
            counters[name] = counters.get(name, 0) + n
    return got, counters


@pytest.mark.parametrize("send_ahead", [False, True])
def test_sharded_relays_deliver_what_one_relay_delivers(send_ahead: bool) -> None:
    one, counters = _fly(1, send_ahead)
    for shards in (2, 3):
        assert _fly(shards, send_ahead) == (one, counters)
    assert counters["dropped_loss"] and counters["dropped_range"] and counters["duplicated"]
    assert sum(len(entries) for per in one.values() for _s, _t, entries, _d in per) > 500


def test_a_relay_limited_to_some_receivers_delivers_to_no_other() -> None:
    got, _ = _fly(1, True)
    bus = MemoryBus()
    relay = RadioRelay(bus, _channel(), RUN, receivers=frozenset({1}))
    relay.start()
    heard: list[str] = []
    bus.subscribe(f"swarm/{RUN}/**", lambda k, _p: heard.append(k))
    for u in range(3):
        odom = Odometry(u, 0, 0.0, (5.0 * u, 0.0, 5.0), (0.0,) * 3)
        bus.put(keys.tx_odom(RUN, u), encode(TxFrame(odom, odom.position)))
    relay.tick(0.5, always_deliver=[1])
    assert {k for k in heard if k.endswith("/rx")} == {keys.rx(RUN, 1)}
    assert got[1]  # the reference run did deliver to UAV 1


# ----------------------------------------------------------------------------- counters add up


def _stats(seq: int, delivered: int, rejected: int = 0) -> RadioStats:
    return RadioStats(seq, 0.1 * seq, (("delivered", delivered),), (("codec", rejected),))


def test_radio_totals_sum_the_shards_and_keep_a_replaced_radio_s_counts() -> None:
    totals = RadioTotals()
    assert totals.merged() is None
    totals.add(0, _stats(3, 10))
    totals.add(1, _stats(2, 7, 1))
    totals.add(0, _stats(1, 4))  # older than what shard 0 said already: ignored
    assert totals.counters() == {"delivered": 17}
    totals.replaced(1)  # shard 1 restarted: its successor counts from 0
    totals.add(1, _stats(0, 2))
    merged = totals.merged()
    assert merged is not None
    assert dict(merged.counters) == {"delivered": 19} and dict(merged.rejects) == {"codec": 1}


def test_radio_totals_keep_a_shard_s_link_rows_across_its_counters_only_messages() -> None:
    rows = ((0, 1, (5, 5, 0)),)
    totals = RadioTotals()
    totals.add(0, RadioStats(0, 1.0, (("sent", 5),), links=rows))
    totals.add(0, RadioStats(1, 1.25, (("sent", 7),)))  # counters only
    merged = totals.merged()
    assert merged is not None and merged.links == rows and dict(merged.counters) == {"sent": 7}
    totals.replaced(0)  # a new process: its own rows, none yet
    totals.add(0, RadioStats(0, 0.25, (("sent", 1),)))
    merged = totals.merged()
    assert merged is not None and merged.links == () and dict(merged.counters) == {"sent": 8}


def test_stats_keys_name_their_shard() -> None:
    assert keys.radio_stats(RUN) == f"swarm/{RUN}/radio/stats"
    assert keys.radio_shard_of(keys.radio_stats(RUN)) == 0
    assert keys.radio_shard_of(keys.radio_stats(RUN, 3)) == 3
    assert keys.radio_shard_of(f"swarm/{RUN}/radio/stats/03") is None
    assert keys.radio_shard_of(f"swarm/{RUN}/radio/ctl") is None
    assert keys.all_radio_stats(RUN) == f"swarm/{RUN}/radio/stats/**"


# ----------------------------------------------------------------------------- credentials


def test_a_mesh_has_router_identities_and_a_sharded_radio_one_id_per_shard(tmp_path: Path) -> None:
    creds = create_run_credentials(tmp_path / "c", RUN, [0, 1], routers=3, radio_shards=2)
    assert router_users(1) == () and router_users(3) == ("router0", "router1", "router2")
    assert users_of([0, 1], 3)[-3:] == router_users(3)
    policy = json.loads(creds.acl_path.read_text())
    subjects = {s["id"]: s for s in policy["subjects"]}
    radio, shard1 = creds.identity("radio"), load_identity(creds.identity_path("radio", 1))
    assert shard1.user == "radio" and shard1.password == radio.password
    assert subjects["radio"]["zids"] == [radio.zid, shard1.zid] and radio.zid != shard1.zid
    # Measured on zenoh 1.10.2: router links match subjects by Zenoh id, never by user name.
    router1 = creds.identity("router1")
    assert subjects["router1"] == {"id": "router1", "zids": [router1.zid]}
    assert f"router1:{router1.password}\n" in creds.users_path.read_text()
    rules = user_rules(RUN, "router1")
    assert {r["flows"][0] for r in rules} == {"ingress", "egress"}
    assert all(set(r["key_exprs"]) == {f"swarm/{RUN}/**", f"@swarm/{RUN}/**"} for r in rules)
    # One router, one radio: no router users, one id for the radio (as before).
    single = access_policy(RUN, {"radio": "ab"})
    assert single["subjects"] == [{"id": "radio", "usernames": ["radio"], "zids": ["ab"]}]


def test_the_radio_may_declare_shard_tokens_and_put_shard_stats() -> None:
    rules = {r["id"]: r["key_exprs"] for r in user_rules(RUN, "radio")}
    assert rules["radio:token"] == [f"@swarm/{RUN}/svc/radio$*/alive"]
    assert keys.all_radio_stats(RUN) in rules["radio:put"]


def test_fault_targets_name_one_shard_or_one_router() -> None:
    assert FaultSpec(1.0, "kill", "radio1").target == "radio1"
    assert FaultSpec(1.0, "restart", "router2").target == "router2"
    with pytest.raises(ValueError, match="target"):
        FaultSpec(1.0, "kill", "radio01")
    with pytest.raises(ValueError, match="target"):
        FaultSpec(1.0, "restart", "recorder1")
