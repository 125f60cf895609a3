"""``swarm compose``: the docker-compose file and Dockerfile that bring a scenario up as containers.

One image (``swarmnet:latest``, built from the project by the generated ``Dockerfile``) runs
every process of the swarm, each service one ``swarm`` invocation (entrypoint ``swarm``)::

    router     swarm router --listen tls/0.0.0.0:7447 --credentials /run/secrets
    radio      swarm radio SCENARIO --connect tls/router:7447 --run RUN [--seed N] --credentials F
    recorder   swarm record SCENARIO --connect tls/router:7447 --run RUN --out /data --credentials F
    uav<K>     swarm uav SCENARIO --id K --connect tls/router:7447 --run RUN [--seed N]
               [--fidelity F] --credentials /run/secrets/uav<K>.json  (one service per UAV id)
    dash       swarm dash --connect tls/router:7447 --run RUN --scenario SCENARIO --credentials F
               (profile ``dashboard``: only with ``--profile dashboard`` or ``compose run``)

Security (``docs/security.md``): ``write_compose`` also writes ``DIR/secrets/``, a fresh
credentials directory of the run (``swarmnet.runtime.credentials``) with mutual TLS
certificates (``swarmnet.runtime.certificates``: a new authority, the router's certificate,
one client certificate per user), and every service gets only its own files as compose
``secrets`` (``/run/secrets/<user>.json``; the router its dictionary, policy and TLS files).
Every link is ``tls/``; the policy requires each user's password *and* certificate. The
router's port is published on the host only with ``publish_router`` (``swarm compose
--publish-router``); then the owner reaches the run with ``swarm radio ctl --connect
tls/127.0.0.1:7447 --credentials DIR/secrets/controller.json``.
The secrets are not part of the generated text (which stays reproducible) and ``secrets`` is in
``.gitignore`` and ``.dockerignore``, so they reach neither the repository nor the image.

With ``clock="lockstep"`` the radio and every UAV get ``--clock lockstep`` and a ``clock``
service (``swarm clock``, the lockstep authority the launcher is under ``swarm run``) waits for
the UAVs, the radio and the recorder, then ticks the run: the recording equals ``swarm sim``'s.

SCENARIO is ``/app/worlds/<file name>`` inside the image (the Dockerfile copies ``worlds/``); a
scenario file from elsewhere is bind-mounted read-only onto that path. Recordings go to the named
volume ``recordings`` (``/data``). The build context is the project root, wherever ``--out``
puts the files, so the root's ``.dockerignore`` applies.

The text is generated deterministically (no timestamps, fixed key order) by a small YAML
emitter: the committed ``docker-compose.yml`` and ``Dockerfile`` at the repository root are the
output for ``worlds/forest9_3d.toml`` and a test keeps them equal. Regenerate them with
``swarm compose worlds/forest9_3d.toml --out .``.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from cli.compose_defaults import ROUTER_PORT
from swarmnet.runtime.credentials import (
    ACL_FILE,
    ROUTER_TLS_FILE,
    USERS_FILE,
    RunCredentials,
    identity_file,
)

IMAGE: Final = "swarmnet:latest"
ROUTER_ENDPOINT: Final = f"tls/router:{ROUTER_PORT}"
ROUTER_LISTEN: Final = f"tls/0.0.0.0:{ROUTER_PORT}"
CONTAINER_WORLDS: Final = "/app/worlds"
DATA_DIR: Final = "/data"
RECORDINGS_VOLUME: Final = "recordings"
DASHBOARD_PROFILE: Final = "dashboard"
COMPOSE_FILE: Final = "docker-compose.yml"
DOCKERFILE: Final = "Dockerfile"
SECRETS_DIR: Final = "secrets"
CONTAINER_SECRETS: Final = "/run/secrets"

PROJECT_ROOT: Final = Path(__file__).resolve().parent.parent
"""The checkout this module lives in: the image's build context."""


@dataclass(frozen=True)
class ComposeSpec:
    """What the generated files depend on (and nothing else, so the output is reproducible)."""

    scenario_file: Path
    """The scenario on the host (resolved path)."""
    uav_ids: tuple[int, ...]
    run: str
    seed: int | None = None
    fidelity: str | None = None
    clock: str = "realtime"
    """``realtime`` or ``lockstep`` (adds the ``clock`` service)."""
    publish_router: bool = False
    """Publish the router's port on the host (for ``swarm dash``/``radio ctl`` from outside)."""

    @property
    def container_scenario(self) -> str:
        """The scenario's path inside the containers (the worlds folder is mounted there)."""
        return f"{CONTAINER_WORLDS}/{self.scenario_file.name}"


@dataclass(frozen=True)
class RunArgs:
    """The ``swarm`` arguments every service of a run shares, and each kind's command."""

    scenario: str
    link: tuple[str, ...]
    seed: tuple[str, ...]
    fidelity: tuple[str, ...]
    clock: tuple[str, ...]

    @classmethod
    def of(cls, spec: ComposeSpec, endpoint: str) -> RunArgs:
        """The arguments of ``spec``'s services, which reach their router at ``endpoint``."""
        return cls(
            scenario=spec.container_scenario,
            link=("--connect", endpoint, "--run", spec.run),
            seed=() if spec.seed is None else ("--seed", str(spec.seed)),
            fidelity=() if spec.fidelity is None else ("--fidelity", spec.fidelity),
            clock=("--clock", "lockstep") if spec.clock == "lockstep" else (),
        )

    def radio(self) -> list[str]:
        """A radio's command (a shard's options are the caller's)."""
        return ["radio", self.scenario, *self.link, *self.seed, *self.clock]

    def recorder(self) -> list[str]:
        """The recorder's command."""
        return ["record", self.scenario, *self.link, *self.clock, "--out", DATA_DIR]

    def uav(self, uid: int) -> list[str]:
        """UAV ``uid``'s command."""
        return ["uav", self.scenario, "--id", str(uid), *self.link, *self.seed, *self.fidelity,
                *self.clock]  # fmt: skip

    def lockstep_clock(self, radios: Sequence[str]) -> list[str]:
        """The lockstep ``clock`` service's command: it waits for ``radios`` and the recorder."""
        awaited = [x for r in radios for x in ("--await-service", r)]
        return ["clock", self.scenario, *self.link, *self.seed, *awaited, "--await-service",
                "record"]  # fmt: skip

    def dash(self) -> list[str]:
        """The dashboard's command."""
        return ["dash", *self.link, "--scenario", self.scenario]


def router_args(port: int) -> list[str]:
    """A router's command, listening on every address at ``port``."""
    return ["router", "--listen", f"tls/0.0.0.0:{port}", "--credentials", CONTAINER_SECRETS]


def add_credentials(out: Mapping[str, list[str]], secrets_of: Callable[[str], list[str]]) -> None:
    """Appends ``--credentials`` (the service's first secret) to every service but the router."""
    for name, argv in out.items():
        if name != "router":
            argv += ["--credentials", f"{CONTAINER_SECRETS}/{secrets_of(name)[0]}"]


def commands(spec: ComposeSpec) -> dict[str, list[str]]:
    """Service name -> ``swarm`` arguments (after the entrypoint), in service order."""
    args = RunArgs.of(spec, ROUTER_ENDPOINT)
    out = {"router": router_args(ROUTER_PORT), "radio": args.radio(), "recorder": args.recorder()}
    for uid in spec.uav_ids:
        out[f"uav{uid}"] = args.uav(uid)
    if spec.clock == "lockstep":
        out["clock"] = args.lockstep_clock(["radio"])
    out["dash"] = args.dash()
    add_credentials(out, service_secrets)
    return out


def service_user(service: str) -> str:
    """The user a service connects as (``uav3`` -> ``uav3``, ``dash`` -> ``monitor``)."""
    return {"dash": "monitor"}.get(service, service)


def service_secrets(service: str) -> list[str]:
    """The secrets (file names in ``DIR/secrets``) mounted into ``service``."""
    if service == "router":
        return [USERS_FILE, ACL_FILE, ROUTER_TLS_FILE]
    return [identity_file(service_user(service))]


def build_and_mounts(spec: ComposeSpec, out_dir: Path) -> tuple[dict[str, str], list[str]]:
    """Every service's ``build`` section and bind mounts, for files written into ``out_dir``
    (resolved): a scenario that is not the image's own copy is mounted over that path."""
    build = {
        "context": _rel(PROJECT_ROOT, out_dir),
        "dockerfile": _rel(out_dir / DOCKERFILE, PROJECT_ROOT),
    }
    bundled = PROJECT_ROOT / "worlds" / spec.scenario_file.name
    mounts: list[str] = []
    if spec.scenario_file.resolve() != bundled:
        mounts = [f"{_rel(spec.scenario_file.resolve(), out_dir)}:{spec.container_scenario}:ro"]
    return build, mounts


def service_entry(
    name: str,
    argv: list[str],
    build: Mapping[str, str],
    mounts: Sequence[str],
    secrets: list[str],
    *,
    ports: Sequence[str] = (),
    radios: Sequence[str] = ("radio",),
) -> dict[str, object]:
    """One service of a compose file: the image, ``argv``, its ``secrets``, the router's
    published ``ports``, what it waits for (UAVs and the clock also for ``radios``, so their
    first broadcasts have somewhere to go), the recordings volume and the dashboard profile."""
    svc: dict[str, object] = {"image": IMAGE, "build": build, "command": argv, "init": True}
    svc["secrets"] = secrets
    volumes = list(mounts)
    if name == "router":
        if ports:
            svc["ports"] = list(ports)
    else:
        later = name.startswith("uav") or name == "clock"
        svc["depends_on"] = ["router", *radios] if later else ["router"]
    if name == "recorder":
        volumes.append(f"{RECORDINGS_VOLUME}:{DATA_DIR}")
    if name == "dash":
        svc["profiles"] = [DASHBOARD_PROFILE]
        svc["stdin_open"] = True
        svc["tty"] = True
    if volumes:
        svc["volumes"] = volumes
    return svc


def secrets_section(
    services: Sequence[str], secrets_of: Callable[[str], list[str]]
) -> dict[str, object]:
    """The top-level ``secrets``: every file a service mounts, once, in first-use order."""
    files = dict.fromkeys(f for name in services for f in secrets_of(name))
    return {f: {"file": f"./{SECRETS_DIR}/{f}"} for f in files}


def compose_document(spec: ComposeSpec, out_dir: Path) -> dict[str, object]:
    """The compose file as plain data (the emitter turns it into YAML)."""
    build, mounts = build_and_mounts(spec, out_dir.resolve())
    # Only when asked: `swarm dash`/`swarm radio ctl` from the host, with credentials.
    ports = [f"{ROUTER_PORT}:{ROUTER_PORT}"] if spec.publish_router else []
    services = {
        name: service_entry(name, argv, build, mounts, service_secrets(name), ports=ports)
        for name, argv in commands(spec).items()
    }
    secrets = secrets_section(list(services), service_secrets)
    return {"services": services, "volumes": {RECORDINGS_VOLUME: {}}, "secrets": secrets}


def compose_text(spec: ComposeSpec, out_dir: Path) -> str:
    """``docker-compose.yml`` for ``spec``, as written into ``out_dir``."""
    header = (
        f"# Generated by `swarm compose` for {spec.scenario_file.name} (run {spec.run}); "
        "regenerate, do not edit.\n"
        "# Up: docker compose up --build    Dashboard: docker compose run --rm dash\n"
        "# Secrets: ./secrets/ (written with this file by swarm compose; docs/security.md)\n"
        "# Docs: docs/dashboard.md\n"
    )
    return header + to_yaml(compose_document(spec, out_dir))


def dockerfile_text() -> str:
    """The one image every service runs (entrypoint ``swarm``)."""
    return """\
# Generated by `swarm compose`; regenerate, do not edit. One image for every swarm process.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \\
    PYTHONDONTWRITEBYTECODE=1 \\
    PIP_NO_CACHE_DIR=1 \\
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# Sources first and scenarios last: editing a world does not reinstall the dependencies.
COPY pyproject.toml README.md ./
COPY swarmnet ./swarmnet
COPY cli ./cli
RUN pip install . && swarm --help > /dev/null
COPY worlds ./worlds

# An unprivileged user; /data is created here so a named volume mounted on it is writable.
RUN useradd --create-home --uid 1000 swarm && mkdir -p /data && chown swarm:swarm /data
USER swarm
VOLUME ["/data"]

EXPOSE 7447
ENTRYPOINT ["swarm"]
CMD ["--help"]
"""


def compose_files(spec: ComposeSpec, out_dir: Path) -> dict[str, str]:
    """File name -> text of what ``swarm compose`` writes into ``out_dir`` for ``spec`` (nothing
    written; ``compose_spec`` makes the spec of a scenario file)."""
    return {COMPOSE_FILE: compose_text(spec, out_dir), DOCKERFILE: dockerfile_text()}


def compose_spec(
    scenario_file: Path,
    *,
    run: str | None = None,
    seed: int | None = None,
    fidelity: str | None = None,
    clock: str = "realtime",
    publish_router: bool = False,
) -> ComposeSpec:
    """The spec of a scenario file; loads it to validate it and learn its UAV ids."""
    from swarmnet.config import load_scenario
    from swarmnet.transport.keys import check_run

    scenario = load_scenario(scenario_file, seed=seed, fidelity=fidelity)
    return ComposeSpec(
        scenario_file=Path(scenario_file).resolve(),
        uav_ids=scenario.uav_ids,
        run=check_run(run or scenario.name),
        seed=seed,
        fidelity=fidelity,
        clock=clock,
        publish_router=publish_router,
    )


def write_compose(spec: ComposeSpec, out_dir: Path) -> list[Path]:
    """Write ``compose_files`` into ``out_dir`` (created if missing), and a fresh credentials
    directory ``out_dir/secrets`` for the run; the paths written (the secrets folder last)."""
    files = compose_files(spec, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in files.items():
        path = out_dir / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    secrets = write_secrets(out_dir / SECRETS_DIR, spec.run, spec.uav_ids)
    written.append(secrets.directory)
    return written


def write_secrets(directory: Path, run: str, uav_ids: tuple[int, ...]) -> RunCredentials:
    """A fresh credentials directory for a deployment, mutual TLS certificates included."""
    from swarmnet.runtime.certificates import generate_tls
    from swarmnet.runtime.credentials import create_run_credentials
    from swarmnet.transport.security import users_of

    router_tls, user_tls = generate_tls(users_of(uav_ids), authority=f"swarmnet {run} CA")
    return create_run_credentials(directory, run, uav_ids, tls=user_tls, router_tls=router_tls)


def _rel(path: Path, start: Path) -> str:
    rel = os.path.relpath(path, start)
    return "." if rel == "." else rel.replace(os.sep, "/")


# ----------------------------------------------------------------------------- YAML emitter

# Plain (unquoted) scalars: conservative, so nothing is read back as another type (YAML 1.1
# reads "7447:7447" as a base-60 number and "no" as false; those get quoted).
_PLAIN = re.compile(r"[A-Za-z_/.][A-Za-z0-9_./-]*")
_RESERVED = frozenset({"y", "n", "yes", "no", "on", "off", "true", "false", "null", "~"})


def _scalar(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        if _PLAIN.fullmatch(value) and value.lower() not in _RESERVED:
            return value
        return json.dumps(value)  # a JSON string is a valid double-quoted YAML scalar
    raise TypeError(f"cannot emit {type(value).__name__} as a YAML scalar")


def to_yaml(data: Mapping[str, object], indent: int = 0) -> str:
    """Block-style YAML of nested mappings; lists of scalars as one-line flow sequences."""
    lines: list[str] = []
    pad = "  " * indent
    for key, value in data.items():
        name = _scalar(key)
        if isinstance(value, Mapping):
            if value:
                lines.append(f"{pad}{name}:")
                lines.append(to_yaml(value, indent + 1).rstrip("\n"))
            else:
                lines.append(f"{pad}{name}: {{}}")
        elif isinstance(value, Sequence) and not isinstance(value, str):
            items = ", ".join(json.dumps(v) if isinstance(v, str) else _scalar(v) for v in value)
            lines.append(f"{pad}{name}: [{items}]")
        else:
            lines.append(f"{pad}{name}: {_scalar(value)}")
    return "\n".join(lines) + "\n"
