"""``swarm compose --hosts H``: one compose project per host, the routers a mesh across them.

``DIR/host-<h>/`` holds what host h runs (``docs/scale-out.md``)::

    docker-compose.yml   its router (``router<h>``: listens on 0.0.0.0:PORT, published on the
                         host, and connects to every other host's router at NAME:PORT), its
                         share of the UAVs (the i-th UAV of the scenario on host i mod H), its
                         radio shards (shard k on host k mod H; K = H by default, so each
                         shard delivers to the UAVs of its own host) and, on host 0, the
                         recorder, the lockstep ``clock`` and the ``dash`` profile
    Dockerfile           the one image (as ``swarm compose`` writes it for one host)
    secrets/             only the credentials of the processes on this host: the router's
                         dictionary, policy and TLS files, its ``router<h>.json``, one
                         identity per process (host 0 also keeps ``controller.json`` for the
                         operator's ``swarm radio ctl`` / ``swarm fault``)

Every link is mutual TLS; the router certificate names ``router`` (what a host's own services
dial) and every host name given (what the other routers dial). The host names are the
addresses the hosts reach each other by (``--host-names``, default ``host-0`` ...), the port is
``--router-port`` (default 7447). Nothing here needs Docker; ``docker compose config`` can check
the files where it is installed.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from cli.compose import (
    CONTAINER_SECRETS,
    DASHBOARD_PROFILE,
    DATA_DIR,
    DOCKERFILE,
    IMAGE,
    PROJECT_ROOT,
    RECORDINGS_VOLUME,
    SECRETS_DIR,
    ComposeSpec,
    _rel,
    dockerfile_text,
    to_yaml,
)
from swarmnet.runtime.credentials import (
    ACL_FILE,
    ROUTER_TLS_FILE,
    USERS_FILE,
    _write_private,
    identity_file,
)

HOST_DIR = "host-{h}"
DEFAULT_PORT = 7447
MAX_HOSTS = 64


@dataclass(frozen=True)
class HostsSpec:
    """A multi-host deployment: the run's spec, the hosts' names, the routers' port, shards."""

    base: ComposeSpec
    host_names: tuple[str, ...]
    router_port: int = DEFAULT_PORT
    radio_shards: int = 0
    """0: one shard per host (at most one per UAV)."""

    def __post_init__(self) -> None:
        n, uavs = len(self.host_names), len(self.base.uav_ids)
        if not 1 <= n <= min(MAX_HOSTS, uavs):
            raise ValueError(f"--hosts: must be in 1..{min(MAX_HOSTS, uavs)}, got {n}")
        if len(set(self.host_names)) != n:
            raise ValueError(f"--host-names: every host needs its own name, got {self.host_names}")
        for name in self.host_names:
            if not name or not all(c.isalnum() or c in "-." for c in name):
                raise ValueError(f"--host-names: not a host name: {name!r}")
        if not 1 <= self.router_port <= 65535:
            raise ValueError(f"--router-port: must be in 1..65535, got {self.router_port}")
        if not 0 <= self.radio_shards <= uavs:
            raise ValueError(f"--radio-shards: must be in 1..{uavs}, got {self.radio_shards}")

    @property
    def hosts(self) -> int:
        """How many hosts (H)."""
        return len(self.host_names)

    @property
    def shards(self) -> int:
        """Radio shards (K): as asked, else one per host."""
        return self.radio_shards or self.hosts

    def uavs_of(self, h: int) -> tuple[int, ...]:
        """The UAVs host ``h`` runs: the i-th UAV of the scenario on host i mod H."""
        return tuple(u for i, u in enumerate(self.base.uav_ids) if i % self.hosts == h)

    def shards_of(self, h: int) -> tuple[int, ...]:
        """The radio shards host ``h`` runs: shard k on host k mod H."""
        return tuple(k for k in range(self.shards) if k % self.hosts == h)

    def router_user(self, h: int) -> str:
        """Host ``h``'s router user: ``router<h>`` in a mesh (none for one host)."""
        return f"router{h}"

    def radio_service(self, k: int) -> str:
        """Service name (and token) of radio shard ``k``."""
        return "radio" if self.shards == 1 else f"radio{k}"


def _radio_identity(spec: HostsSpec, k: int) -> str:
    return identity_file("radio", k if spec.shards > 1 else 0)


def host_commands(spec: HostsSpec, h: int) -> dict[str, list[str]]:
    """Service name -> ``swarm`` arguments of host ``h``'s services, in service order."""
    base = spec.base
    scenario, run, port = base.container_scenario, base.run, spec.router_port
    seed = [] if base.seed is None else ["--seed", str(base.seed)]
    fidelity = [] if base.fidelity is None else ["--fidelity", base.fidelity]
    link = ["--connect", f"tls/router:{port}", "--run", run]
    lockstep = base.clock == "lockstep"
    clock = ["--clock", "lockstep"] if lockstep else []
    router = ["router", "--listen", f"tls/0.0.0.0:{port}", "--credentials", CONTAINER_SECRETS]
    if spec.hosts > 1:
        router += ["--name", spec.router_user(h)]
        for other, name in enumerate(spec.host_names):
            if other != h:
                router += ["--connect", f"tls/{name}:{port}"]
    out: dict[str, list[str]] = {"router": router}
    radios = [spec.radio_service(k) for k in range(spec.shards)]
    for k in spec.shards_of(h):
        argv = ["radio", scenario, *link, *seed, *clock]
        if spec.shards > 1:
            argv += ["--shard", str(k), "--shards", str(spec.shards)]
            if k == 0 and not lockstep:
                for later in radios[1:]:  # the start authority waits for the other shards
                    argv += ["--await-service", later]
        out[spec.radio_service(k)] = argv
    if h == 0:
        out["recorder"] = ["record", scenario, *link, *clock, "--out", DATA_DIR]
    for uid in spec.uavs_of(h):
        out[f"uav{uid}"] = ["uav", scenario, "--id", str(uid), *link, *seed, *fidelity, *clock]
    if h == 0:
        if lockstep:
            awaited = [x for r in radios for x in ("--await-service", r)]
            out["clock"] = ["clock", scenario, *link, *seed, *awaited, "--await-service", "record"]
        out["dash"] = ["dash", *link, "--scenario", scenario]
    for name, argv in out.items():
        if name != "router":
            argv += ["--credentials", f"{CONTAINER_SECRETS}/{host_secrets(spec, h, name)[0]}"]
    return out


def host_secrets(spec: HostsSpec, h: int, service: str) -> list[str]:
    """The secrets (file names in the host's ``secrets/``) mounted into ``service``."""
    if service == "router":
        own = [identity_file(spec.router_user(h))] if spec.hosts > 1 else []
        return [USERS_FILE, ACL_FILE, ROUTER_TLS_FILE, *own]
    if service.startswith("radio"):
        k = int(service[5:]) if service[5:] else 0
        return [_radio_identity(spec, k)]
    user = {"dash": "monitor", "recorder": "recorder"}.get(service, service)
    return [identity_file(user)]


def host_users(spec: HostsSpec, h: int) -> set[str]:
    """Who connects to host ``h``'s router: its processes, the other routers (and on host 0
    the operator's ``swarm radio ctl`` / ``swarm fault``)."""
    users = {{"dash": "monitor"}.get(n, n) for n in host_commands(spec, h) if n != "router"}
    users = {"radio" if u.startswith("radio") else u for u in users}
    if spec.hosts > 1:
        users |= {spec.router_user(r) for r in range(spec.hosts)}
    if h == 0:
        users.add("controller")
    return users


def host_document(spec: HostsSpec, h: int, out_dir: Path) -> dict[str, object]:
    """Host ``h``'s compose file as plain data, as written into ``out_dir`` (its folder)."""
    base = spec.base
    out_dir = out_dir.resolve()
    build = {
        "context": _rel(PROJECT_ROOT, out_dir),
        "dockerfile": _rel(out_dir / DOCKERFILE, PROJECT_ROOT),
    }
    bundled = PROJECT_ROOT / "worlds" / base.scenario_file.name
    mounts: list[str] = []
    if base.scenario_file.resolve() != bundled:
        mounts = [f"{_rel(base.scenario_file.resolve(), out_dir)}:{base.container_scenario}:ro"]
    commands = host_commands(spec, h)
    local_radios = [n for n in commands if n.startswith("radio")]
    services: dict[str, object] = {}
    for name, argv in commands.items():
        svc: dict[str, object] = {"image": IMAGE, "build": build, "command": argv, "init": True}
        svc["secrets"] = host_secrets(spec, h, name)
        volumes = list(mounts)
        if name == "router":
            # The other hosts' routers dial this one: its port is published on the host.
            svc["ports"] = [f"{spec.router_port}:{spec.router_port}"]
        else:
            later = name.startswith("uav") or name == "clock"
            svc["depends_on"] = ["router", *local_radios] if later else ["router"]
        if name == "recorder":
            volumes.append(f"{RECORDINGS_VOLUME}:{DATA_DIR}")
        if name == "dash":
            svc["profiles"] = [DASHBOARD_PROFILE]
            svc["stdin_open"] = True
            svc["tty"] = True
        if volumes:
            svc["volumes"] = volumes
        services[name] = svc
    secrets = {
        f: {"file": f"./{SECRETS_DIR}/{f}"}
        for f in dict.fromkeys(f for name in services for f in host_secrets(spec, h, name))
    }
    doc: dict[str, object] = {"services": services}
    if h == 0:
        doc["volumes"] = {RECORDINGS_VOLUME: {}}
    doc["secrets"] = secrets
    return doc


def host_text(spec: HostsSpec, h: int, out_dir: Path) -> str:
    """``host-<h>/docker-compose.yml``."""
    names = ", ".join(spec.host_names)
    header = (
        f"# Generated by `swarm compose --hosts {spec.hosts}` for {spec.base.scenario_file.name} "
        f"(run {spec.base.run}): host {h} ({spec.host_names[h]}) of {names}; regenerate, do "
        "not edit.\n"
        f"# Up on {spec.host_names[h]}: docker compose up --build (every host; the routers find "
        f"each other on port {spec.router_port})\n"
        "# Secrets: ./secrets/ (this host's processes only; docs/scale-out.md)\n"
    )
    return header + to_yaml(host_document(spec, h, out_dir))


def write_hosts(spec: HostsSpec, out_dir: Path) -> list[Path]:
    """Write every ``host-<h>/`` folder into ``out_dir``; the compose files written."""
    from swarmnet.runtime.certificates import generate_tls
    from swarmnet.runtime.credentials import create_run_credentials
    from swarmnet.transport.security import users_of

    base = spec.base
    routers = spec.hosts if spec.hosts > 1 else 1
    users = users_of(base.uav_ids, routers)
    router_tls, user_tls = generate_tls(
        users, authority=f"swarmnet {base.run} CA", router_names=spec.host_names
    )
    written = []
    with tempfile.TemporaryDirectory() as tmp:
        every = create_run_credentials(
            Path(tmp) / "all", base.run, base.uav_ids, tls=user_tls, router_tls=router_tls,
            routers=routers, radio_shards=spec.shards,
        )  # fmt: skip
        for h in range(spec.hosts):
            folder = out_dir / HOST_DIR.format(h=h)
            folder.mkdir(parents=True, exist_ok=True)
            compose = folder / "docker-compose.yml"
            compose.write_text(host_text(spec, h, folder), encoding="utf-8")
            (folder / DOCKERFILE).write_text(dockerfile_text(), encoding="utf-8")
            secrets = folder / SECRETS_DIR
            secrets.mkdir(mode=0o700, exist_ok=True)
            needed = {f for name in host_commands(spec, h) for f in host_secrets(spec, h, name)}
            if h == 0:
                needed.add(identity_file("controller"))
            for name in sorted(needed - {USERS_FILE}):
                shutil.copy2(every.directory / name, secrets / name)  # keeps mode 0600
            # The router's dictionary: only the passwords of those who connect to it.
            lines = (every.directory / USERS_FILE).read_text().splitlines(keepends=True)
            mine = host_users(spec, h)
            _write_private(
                secrets / USERS_FILE, "".join(ln for ln in lines if ln.split(":")[0] in mine)
            )
            written.append(compose)
    return written
