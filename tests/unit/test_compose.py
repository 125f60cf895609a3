"""``swarm compose``: the committed files are the generated ones; every command is valid."""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path
from typing import Any

import pytest

from cli.compose import (
    COMPOSE_FILE,
    CONTAINER_WORLDS,
    DASHBOARD_PROFILE,
    DATA_DIR,
    DOCKERFILE,
    IMAGE,
    PROJECT_ROOT,
    RECORDINGS_VOLUME,
    ROUTER_ENDPOINT,
    ROUTER_PORT,
    SECRETS_DIR,
    compose_files,
    compose_spec,
    service_user,
    to_yaml,
)
from cli.main import build_parser, main
from swarmnet.runtime.credentials import ACL_FILE, ROUTER_TLS_FILE, USERS_FILE, load_identity

FOREST = PROJECT_ROOT / "worlds" / "forest9_3d.toml"

# ----------------------------------------------------------------------------- a strict reader


def parse_yaml(text: str) -> dict[str, Any]:
    """Read the YAML subset the generator writes, refusing anything else.

    Block mappings indented by two spaces; values are plain scalars, JSON strings, JSON flow
    lists, ``{}``, ``true``/``false`` or integers. Comment lines are skipped.
    """
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]

    def value(raw: str) -> Any:
        if raw[0] in '["{':
            return json.loads(raw)
        if raw in ("true", "false"):
            return raw == "true"
        if re.fullmatch(r"-?\d+", raw):
            return int(raw)
        if re.fullmatch(r"[A-Za-z_/.][A-Za-z0-9_./-]*", raw):
            return raw
        raise ValueError(f"not in the generator's YAML subset: {raw!r}")

    def block(i: int, indent: int) -> tuple[dict[str, Any], int]:
        out: dict[str, Any] = {}
        while i < len(lines):
            line = lines[i]
            depth = len(line) - len(line.lstrip(" "))
            if depth < indent:
                break
            if depth != indent:
                raise ValueError(f"bad indentation: {line!r}")
            key, sep, rest = line.strip().partition(":")
            if not sep or not re.fullmatch(r"[A-Za-z0-9_.-]+", key) or key in out:
                raise ValueError(f"bad or repeated key: {line!r}")
            rest = rest.strip()
            if rest:
                out[key], i = value(rest), i + 1
            else:
                out[key], i = block(i + 1, indent + 2)
        return out, i

    doc, end = block(0, 0)
    if end != len(lines):
        raise ValueError(f"unparsed line: {lines[end]!r}")
    return doc


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


# ----------------------------------------------------------------------------- tests


@pytest.fixture(scope="module")
def committed() -> dict[str, Any]:
    return parse_yaml((PROJECT_ROOT / COMPOSE_FILE).read_text())


def test_committed_files_are_the_generated_ones() -> None:
    files = compose_files(compose_spec(FOREST), PROJECT_ROOT)
    assert (PROJECT_ROOT / COMPOSE_FILE).read_text() == files[COMPOSE_FILE], (
        "docker-compose.yml is stale: run `swarm compose worlds/forest9_3d.toml --out .`"
    )
    assert (PROJECT_ROOT / DOCKERFILE).read_text() == files[DOCKERFILE]
    # Deterministic: a second run gives the same bytes.
    assert compose_files(compose_spec(FOREST), PROJECT_ROOT) == files


def test_services_of_forest9(committed: dict[str, Any]) -> None:
    services = committed["services"]
    uavs = [f"uav{k}" for k in range(9)]
    assert list(services) == ["router", "radio", "recorder", *uavs, "dash"]
    for name, svc in services.items():
        assert svc["image"] == IMAGE and svc["build"] == {
            "context": ".",
            "dockerfile": "Dockerfile",
        }
        assert svc["init"] is True  # signals reach `swarm` (not PID 1) and children are reaped
        if name != "router":
            assert "router" in svc["depends_on"]
    assert "ports" not in services["router"], "published only with --publish-router"
    # Each service gets only its own secret; the router the dictionary and the policy.
    assert services["router"]["secrets"] == [USERS_FILE, ACL_FILE, ROUTER_TLS_FILE]
    assert services["uav3"]["secrets"] == ["uav3.json"]
    assert services["dash"]["secrets"] == ["monitor.json"]
    assert committed["secrets"]["uav3.json"] == {"file": f"./{SECRETS_DIR}/uav3.json"}
    assert "controller.json" not in committed["secrets"], "no service commands the radio"
    assert services["recorder"]["volumes"] == [f"{RECORDINGS_VOLUME}:{DATA_DIR}"]
    assert committed["volumes"] == {RECORDINGS_VOLUME: {}}
    dash = services["dash"]
    assert dash["profiles"] == [DASHBOARD_PROFILE] and dash["tty"] and dash["stdin_open"]
    assert all("profiles" not in services[n] for n in services if n != "dash")
    for k, name in enumerate(uavs):
        command = services[name]["command"]
        assert command[:4] == ["uav", f"{CONTAINER_WORLDS}/forest9_3d.toml", "--id", str(k)]
        assert "radio" in services[name]["depends_on"]


def test_every_command_is_a_valid_swarm_invocation(committed: dict[str, Any]) -> None:
    parsers = subcommands()
    parser = build_parser()
    checked = set()
    for name, svc in committed["services"].items():
        argv = svc["command"]
        assert all(isinstance(a, str) for a in argv)
        command = argv[0]
        assert command in parsers, f"{name}: {command!r} is not a swarm sub-command"
        args = parser.parse_args(argv)  # exits (code 2) on any invalid argument
        assert args.command == command
        if hasattr(args, "connect") and command != "router":
            assert args.connect == ROUTER_ENDPOINT
        if hasattr(args, "run"):
            assert args.run == "forest9_3d"
        checked.add(command)
    assert checked == {"router", "radio", "record", "uav", "dash"}


def test_dash_command_parses_into_its_options(committed: dict[str, Any]) -> None:
    args = build_parser().parse_args(committed["services"]["dash"]["command"])
    assert (args.connect, args.run, args.scenario) == (
        ROUTER_ENDPOINT,
        "forest9_3d",
        f"{CONTAINER_WORLDS}/forest9_3d.toml",
    )


def test_scenario_paths_exist_in_the_image(committed: dict[str, Any]) -> None:
    dockerfile = (PROJECT_ROOT / DOCKERFILE).read_text()
    assert dockerfile.startswith("# ") and "\nFROM python:3.11-slim\n" in dockerfile
    assert "COPY worlds ./worlds" in dockerfile and "WORKDIR /app" in dockerfile
    assert 'ENTRYPOINT ["swarm"]' in dockerfile and "RUN pip install ." in dockerfile
    for svc in committed["services"].values():
        for arg in svc["command"]:
            if arg.startswith(f"{CONTAINER_WORLDS}/"):
                assert (PROJECT_ROOT / "worlds" / Path(arg).name).is_file()


def test_dockerignore_keeps_what_the_image_copies() -> None:
    ignored = {
        ln.strip()
        for ln in (PROJECT_ROOT / ".dockerignore").read_text().splitlines()
        if ln.strip() and not ln.startswith("#")
    }
    copied = re.findall(r"^COPY (.+) \S+$", (PROJECT_ROOT / DOCKERFILE).read_text(), re.M)
    for sources in copied:
        for src in sources.split():
            assert src not in ignored, f"{src} is copied but ignored"
    assert ".venv" in ignored and ".git" in ignored


def test_swarm_compose_writes_to_out(tmp_path: Path) -> None:
    out = tmp_path / "deploy"
    code = main(
        ["compose", "nav_planar_5", "--out", str(out), "--seed", "3", "--fidelity", "multirotor"]
    )
    assert code == 0
    doc = parse_yaml((out / COMPOSE_FILE).read_text())
    assert (out / DOCKERFILE).read_text() == (PROJECT_ROOT / DOCKERFILE).read_text()
    services = doc["services"]
    assert [n for n in services if n.startswith("uav")] == [f"uav{k}" for k in range(5)]
    uav = services["uav2"]["command"]
    assert uav[uav.index("--seed") + 1] == "3" and uav[uav.index("--fidelity") + 1] == "multirotor"
    radio = services["radio"]["command"]
    assert radio[radio.index("--seed") + 1] == "3"
    assert "--seed" not in services["recorder"]["command"]
    assert services["radio"]["command"][services["radio"]["command"].index("--run") + 1] == (
        "nav_planar_5"
    )
    # The build context is the project, wherever the files went.
    build = services["router"]["build"]
    assert (out / build["context"]).resolve() == PROJECT_ROOT
    assert (PROJECT_ROOT / build["dockerfile"]).resolve() == (out / DOCKERFILE).resolve()
    assert all("volumes" not in s for n, s in services.items() if n != "recorder")
    # The run's credentials: private, one identity per service, the controller's for the owner.
    secrets = out / SECRETS_DIR
    assert secrets.stat().st_mode & 0o777 == 0o700
    for name in (USERS_FILE, ACL_FILE, ROUTER_TLS_FILE, "uav2.json", "controller.json"):
        assert (secrets / name).stat().st_mode & 0o777 == 0o600, name
    # Mutual TLS: every identity carries its certificate; the policy requires it.
    assert load_identity(secrets / "uav2.json").tls is not None
    policy = json.loads((secrets / ACL_FILE).read_text())
    assert all(s["cert_common_names"] == [s["id"]] for s in policy["subjects"])
    assert services["radio"]["command"][services["radio"]["command"].index("--connect") + 1] == (
        ROUTER_ENDPOINT
    )
    parser = build_parser()
    for name, svc in services.items():
        args = parser.parse_args(svc["command"])
        if name != "router":
            ident = load_identity(secrets / Path(args.credentials).name)
            assert ident.run == "nav_planar_5" and ident.user == service_user(name)
    # A second compose writes new passwords: nothing is shared between deployments.
    before = (secrets / "uav2.json").read_text()
    assert main(["compose", "nav_planar_5", "--out", str(out), "--publish-router"]) == 0
    assert (secrets / "uav2.json").read_text() != before
    router = parse_yaml((out / COMPOSE_FILE).read_text())["services"]["router"]
    assert router["ports"] == [f"{ROUTER_PORT}:{ROUTER_PORT}"]


def test_scenario_from_elsewhere_is_mounted(tmp_path: Path) -> None:
    custom = tmp_path / "my_world.toml"
    shutil.copy(PROJECT_ROOT / "worlds" / "boids_3d_4.toml", custom)
    assert main(["compose", str(custom), "--out", str(tmp_path), "--run", "exp-1"]) == 0
    doc = parse_yaml((tmp_path / COMPOSE_FILE).read_text())
    mount = f"my_world.toml:{CONTAINER_WORLDS}/my_world.toml:ro"
    for name, svc in doc["services"].items():
        assert mount in svc["volumes"], name
        if name != "router":
            assert svc["command"][svc["command"].index("--run") + 1] == "exp-1"


def test_bad_input_exits_2(tmp_path: Path) -> None:
    assert main(["compose", "no_such_world", "--out", str(tmp_path)]) == 2
    assert main(["compose", "nav_planar_5", "--out", str(tmp_path), "--run", "a/b"]) == 2
    assert not (tmp_path / COMPOSE_FILE).exists()


def test_yaml_emitter_quotes_what_would_change_type() -> None:
    data = {"a": {"p": "7447:7447", "b": "no", "num": "12", "ok": "x/y.z", "e": {}}}
    text = to_yaml(data)
    assert parse_yaml(text) == data
    assert '"7447:7447"' in text and '"no"' in text and '"12"' in text and "ok: x/y.z" in text


def test_lockstep_compose_adds_the_clock_service(tmp_path: Path) -> None:
    assert main(["compose", "nav_planar_5", "--out", str(tmp_path), "--clock", "lockstep"]) == 0
    services = parse_yaml((tmp_path / COMPOSE_FILE).read_text())["services"]
    assert list(services) == ["router", "radio", "recorder", *(f"uav{k}" for k in range(5)),
                              "clock", "dash"]  # fmt: skip
    parser = build_parser()
    # The recorder too: it picks the recording's time base by the clock.
    for name in ("radio", "recorder", "uav0", "uav4"):
        assert parser.parse_args(services[name]["command"]).clock == "lockstep"
    clock = parser.parse_args(services["clock"]["command"])
    assert clock.command == "clock" and clock.await_service == ["radio", "record"]
    assert services["clock"]["depends_on"] == ["router", "radio"]
    # The dashboard follows whichever clock runs; realtime has no clock service.
    assert main(["compose", "nav_planar_5", "--out", str(tmp_path / "rt")]) == 0
    assert "clock" not in parse_yaml((tmp_path / "rt" / COMPOSE_FILE).read_text())["services"]
