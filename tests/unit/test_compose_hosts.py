"""``swarm compose --hosts H``: one consistent compose project per host (``docs/scale-out.md``).

The files are read back with the strict reader of ``test_compose`` and checked against each
other: every UAV on exactly one host, every radio shard once, every router dialling every
other host's router, every command a valid ``swarm`` invocation whose credentials file is in
that host's ``secrets/`` (and nothing else is), each router's dictionary holding only the
passwords of those who connect to it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from test_compose import parse_yaml

from cli.compose import COMPOSE_FILE, SECRETS_DIR
from cli.compose_hosts import HOST_DIR
from cli.main import build_parser, main
from swarmnet.runtime.credentials import ACL_FILE, ROUTER_TLS_FILE, USERS_FILE, load_identity

NAMES = ("alpha", "beta.lab", "10.0.0.7")


def _hosts(out: Path, *extra: str) -> list[dict[str, Any]]:
    code = main(["compose", "nav_3d_5", "--hosts", "3", "--host-names", ",".join(NAMES),
                 "--router-port", "7500", "--out", str(out), *extra])  # fmt: skip
    assert code == 0
    return [parse_yaml((out / HOST_DIR.format(h=h) / COMPOSE_FILE).read_text()) for h in range(3)]


def _opt(argv: list[str], name: str) -> list[str]:
    return [argv[i + 1] for i, a in enumerate(argv) if a == name]


def test_every_host_has_its_router_its_uavs_and_its_shard(tmp_path: Path) -> None:
    docs = _hosts(tmp_path)
    parser = build_parser()
    uavs: list[int] = []
    shards: list[int] = []
    for h, doc in enumerate(docs):
        services = doc["services"]
        router = services["router"]["command"]
        assert _opt(router, "--listen") == ["tls/0.0.0.0:7500"]
        assert _opt(router, "--name") == [f"router{h}"]
        assert _opt(router, "--connect") == [f"tls/{n}:7500" for i, n in enumerate(NAMES) if i != h]
        assert services["router"]["ports"] == ["7500:7500"]
        secrets = tmp_path / HOST_DIR.format(h=h) / SECRETS_DIR
        used = set()
        for name, svc in services.items():
            args = parser.parse_args(svc["command"])  # exits (code 2) on any invalid argument
            used |= set(svc["secrets"])
            assert set(svc["secrets"]) <= set(doc["secrets"])
            if name == "router":
                continue
            assert args.connect == "tls/router:7500" and args.run == "nav_3d_5"
            ident = load_identity(secrets / Path(args.credentials).name)
            assert ident.tls is not None and ident.run == "nav_3d_5"
            if name.startswith("uav"):
                assert ident.user == name and "router" in svc["depends_on"]
                uavs.append(args.id)
            if name.startswith("radio"):
                assert ident.user == "radio" and args.shards == 3
                assert args.shard % 3 == h  # shard k on host k mod H
                shards.append(args.shard)
        on_disk = {p.name for p in secrets.iterdir()}
        assert on_disk == used | ({"controller.json"} if h == 0 else set())
        assert all((secrets / f).stat().st_mode & 0o777 == 0o600 for f in on_disk)
        # Only host 0 records, and its UAVs... every host's UAVs are its share, round-robin.
        assert ("recorder" in services) == (h == 0) and ("dash" in services) == (h == 0)
        assert [int(n[3:]) for n in services if n.startswith("uav")] == list(range(h, 5, 3))
        dictionary = {ln.split(":")[0] for ln in (secrets / USERS_FILE).read_text().splitlines()}
        local = {f"uav{u}" for u in range(h, 5, 3)} | {"radio", "router0", "router1", "router2"}
        assert dictionary == local | ({"recorder", "monitor", "controller"} if h == 0 else set())
    assert sorted(uavs) == [0, 1, 2, 3, 4] and sorted(shards) == [0, 1, 2]
    # Shard 0 starts the run once the other shards are up.
    first = docs[0]["services"]["radio0"]["command"]
    assert _opt(first, "--await-service") == ["radio1", "radio2"]
    # One run: the same policy everywhere; the routers' subjects are their Zenoh ids.
    folders = [tmp_path / HOST_DIR.format(h=h) / SECRETS_DIR for h in range(3)]
    policies = [(folder / ACL_FILE).read_text() for folder in folders]
    assert policies[0] == policies[1] == policies[2]
    subjects = {s["id"]: s for s in json.loads(policies[0])["subjects"]}
    router1 = load_identity(tmp_path / HOST_DIR.format(h=1) / SECRETS_DIR / "router1.json")
    assert subjects["router1"] == {"id": "router1", "zids": [router1.zid]}


def test_the_router_certificate_names_every_host(tmp_path: Path) -> None:
    from cryptography import x509

    _hosts(tmp_path)
    tls = json.loads((tmp_path / HOST_DIR.format(h=2) / SECRETS_DIR / ROUTER_TLS_FILE).read_text())
    cert = x509.load_pem_x509_certificate(tls["cert"].encode())
    alt = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    names = set(alt.get_values_for_type(x509.DNSName))
    assert {"router", "alpha", "beta.lab", "10.0.0.7"} <= names


def test_lockstep_hosts_have_one_clock_awaiting_every_shard(tmp_path: Path) -> None:
    docs = _hosts(tmp_path, "--clock", "lockstep", "--radio-shards", "2")
    clock = docs[0]["services"]["clock"]["command"]
    assert _opt(clock, "--await-service") == ["radio0", "radio1", "record"]
    assert all("clock" not in d["services"] for d in docs[1:])
    assert "radio0" in docs[0]["services"] and "radio1" in docs[1]["services"]
    assert not any(n.startswith("radio") for n in docs[2]["services"])
    for doc in docs:
        for name, svc in doc["services"].items():
            if name.startswith(("uav", "radio")):
                assert _opt(svc["command"], "--clock") == ["lockstep"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--hosts", "0"], "--hosts:"),
        (["--hosts", "6"], "--hosts:"),
        (["--hosts", "2", "--host-names", "a"], "--host-names:"),
        (["--hosts", "2", "--host-names", "a,a"], "--host-names:"),
        (["--hosts", "2", "--router-port", "0"], "--router-port:"),
        (["--hosts", "2", "--radio-shards", "9"], "--radio-shards:"),
        (["--radio-shards", "2"], "--radio-shards: needs --hosts"),
    ],
)
def test_bad_host_layouts_exit_2_naming_the_option(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["compose", "nav_3d_5", "--out", str(tmp_path), *args]) == 2
    assert message in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
