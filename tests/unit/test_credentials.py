"""Credentials on disk and the policy built from a run's keys (no network)."""

from __future__ import annotations

import json
import stat
from pathlib import Path

import pytest

from swarmnet.errors import ConfigError
from swarmnet.runtime import credentials
from swarmnet.runtime.credentials import (
    RunSecurity,
    create_run_credentials,
    find_identity,
    load_identity,
)
from swarmnet.transport import keys
from swarmnet.transport.base import key_matches
from swarmnet.transport.security import Identity, access_policy, user_rules, users_of


def _may(run: str, user: str, message: str, flow: str, key: str) -> bool:
    return any(
        message in r["messages"] and flow in r["flows"]
        and any(key_matches(k, key) for k in r["key_exprs"])
        for r in user_rules(run, user)
    )  # fmt: skip


def test_files_are_private_and_every_user_has_its_own_secret(tmp_path: Path) -> None:
    creds = create_run_credentials(tmp_path / "c", "r1", [0, 3])
    assert stat.S_IMODE(creds.directory.stat().st_mode) == 0o700
    users = users_of([0, 3])
    assert users == ("uav0", "uav3", "radio", "recorder", "clock", "monitor", "controller")
    idents = [creds.identity(u) for u in users]
    for path in creds.directory.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == 0o600, path
    assert len({i.password for i in idents}) == len({i.zid for i in idents}) == len(users)
    lines = creds.users_path.read_text().splitlines()
    assert lines == [f"{i.user}:{i.password}" for i in idents]
    policy = json.loads(creds.acl_path.read_text())
    assert policy["enabled"] and policy["default_permission"] == "deny"
    assert {s["id"]: s["zids"] for s in policy["subjects"]} == {i.user: [i.zid] for i in idents}


def test_the_policy_follows_the_issue_table() -> None:
    run = "r1"
    # UAV 3: its own keys out, its rx and the clock in; nothing of UAV 1's.
    assert _may(run, "uav3", "put", "ingress", keys.tx_odom(run, 3))
    assert _may(run, "uav3", "put", "ingress", keys.truth(run, 3))
    assert not _may(run, "uav3", "put", "ingress", keys.tx_odom(run, 1))
    assert not _may(run, "uav3", "put", "ingress", keys.rx(run, 3))
    assert not _may(run, "uav3", "put", "ingress", keys.radio_ctl(run))
    assert _may(run, "uav3", "put", "egress", keys.rx(run, 3))
    assert not _may(run, "uav3", "put", "egress", keys.rx(run, 1))
    assert not _may(run, "uav3", "put", "egress", keys.tx_odom(run, 1))
    # The radio: every frame in, every rx out; never a truth.
    assert _may(run, "radio", "put", "egress", keys.tx_odom(run, 12))
    assert _may(run, "radio", "put", "ingress", keys.rx(run, 12))
    assert not _may(run, "radio", "put", "ingress", keys.truth(run, 12))
    assert not _may(run, "radio", "put", "ingress", keys.radio_ctl(run))
    # Readers only read; only the controller commands.
    for reader in ("recorder", "monitor"):
        assert _may(run, reader, "put", "egress", keys.truth(run, 2))
        assert not any("ingress" in r["flows"] and "put" in r["messages"]
                       for r in user_rules(run, reader))  # fmt: skip
    assert _may(run, "controller", "put", "ingress", keys.radio_ctl(run))
    assert not _may(run, "controller", "put", "ingress", keys.tx_odom(run, 0))
    # Another run's keys are nobody's.
    assert not _may(run, "radio", "put", "egress", keys.tx_odom("r2", 0))
    with pytest.raises(ValueError, match="unknown user"):
        user_rules(run, "root")


def test_mutual_tls_subjects_also_name_the_certificate() -> None:
    policy = access_policy("r", {"uav0": "ab"}, cert_common_names=True)
    assert policy["subjects"] == [
        {"id": "uav0", "usernames": ["uav0"], "zids": ["ab"], "cert_common_names": ["uav0"]}
    ]


def test_identity_is_found_by_run_and_checked(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))
    security = RunSecurity.create("r9", [0])
    try:
        assert credentials.runs_root().stat().st_mode & 0o077 == 0
        assert find_identity("r9", "controller", None).user == "controller"
        assert security.child_args("uav0")[0] == "--credentials"
        path = Path(security.child_args("uav0")[1])
        assert find_identity("r9", "uav0", path) == load_identity(path)
        with pytest.raises(ConfigError, match="for run 'r9', not 'r8'"):
            find_identity("r8", "uav0", path)
        with pytest.raises(ConfigError, match="or --insecure"):
            find_identity("r8", "uav0", None)
    finally:
        security.remove()
    assert not credentials.run_dir("r9").exists()
    insecure = RunSecurity.create("r9", [0], secure=False)
    assert insecure.child_args("uav0") == ["--insecure"] and insecure.client_config("x") == {}
    assert insecure.report() == {"authentication": False, "access_control": False}


def test_bad_identity_files_are_one_line_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"run": "r", "user": "u"}')
    with pytest.raises(ConfigError, match="needs run, user, password and zid"):
        load_identity(bad)
    with pytest.raises(ConfigError, match="no such file"):
        load_identity(tmp_path / "missing.json")
    with pytest.raises(ValueError, match="zid"):
        Identity("r", "u", "p", "XYZ")


def test_compose_certificates_bind_each_user_to_its_common_name() -> None:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    from swarmnet.runtime.certificates import generate_tls

    router, users = generate_tls(["uav0", "controller"], authority="test CA")
    ca = x509.load_pem_x509_certificate(router.ca.encode())
    for name, files in [("router", router), *users.items()]:
        cert = x509.load_pem_x509_certificate(files.cert.encode())
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == name
        cert.verify_directly_issued_by(ca)  # raises if another authority signed it
        assert "PRIVATE KEY" in files.key and files.ca == router.ca
    alt = x509.load_pem_x509_certificate(router.cert.encode()).extensions.get_extension_for_class(
        x509.SubjectAlternativeName
    )
    assert {"router", "localhost"} <= set(alt.value.get_values_for_type(x509.DNSName))
