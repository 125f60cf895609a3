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
    COMPOSE_FILE,
    DOCKERFILE,
    RECORDINGS_VOLUME,
    ROUTER_PORT,
    SECRETS_DIR,
    ComposeSpec,
    RunArgs,
    add_credentials,
    build_and_mounts,
    dockerfile_text,
    router_args,
    secrets_section,
    service_entry,
    service_user,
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
DEFAULT_PORT = ROUTER_PORT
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
    args = RunArgs.of(spec.base, f"tls/router:{spec.router_port}")
    router = router_args(spec.router_port)
    if spec.hosts > 1:
        router += ["--name", spec.router_user(h)]
        for other, name in enumerate(spec.host_names):
            if other != h:
                router += ["--connect", f"tls/{name}:{spec.router_port}"]
    out: dict[str, list[str]] = {"router": router}
    radios = [spec.radio_service(k) for k in range(spec.shards)]
    for k in spec.shards_of(h):
        argv = args.radio()
        if spec.shards > 1:
            argv += ["--shard", str(k), "--shards", str(spec.shards)]
            if k == 0 and not args.clock:
                for later in radios[1:]:  # the start authority waits for the other shards
                    argv += ["--await-service", later]
        out[spec.radio_service(k)] = argv
    if h == 0:
        out["recorder"] = args.recorder()
    for uid in spec.uavs_of(h):
        out[f"uav{uid}"] = args.uav(uid)
    if h == 0:
        if args.clock:
            out["clock"] = args.lockstep_clock(radios)
        out["dash"] = args.dash()
    add_credentials(out, lambda name: host_secrets(spec, h, name))
    return out


def host_secrets(spec: HostsSpec, h: int, service: str) -> list[str]:
    """The secrets (file names in the host's ``secrets/``) mounted into ``service``."""
    if service == "router":
        own = [identity_file(spec.router_user(h))] if spec.hosts > 1 else []
        return [USERS_FILE, ACL_FILE, ROUTER_TLS_FILE, *own]
    if service.startswith("radio"):
        k = int(service[5:]) if service[5:] else 0
        return [_radio_identity(spec, k)]
    return [identity_file(service_user(service))]


def host_users(spec: HostsSpec, h: int) -> set[str]:
    """Who connects to host ``h``'s router: its processes, the other routers (and on host 0
    the operator's ``swarm radio ctl`` / ``swarm fault``)."""
    users = {service_user(n) for n in host_commands(spec, h) if n != "router"}
    users = {"radio" if u.startswith("radio") else u for u in users}
    if spec.hosts > 1:
        users |= {spec.router_user(r) for r in range(spec.hosts)}
    if h == 0:
        users.add("controller")
    return users


def host_document(spec: HostsSpec, h: int, out_dir: Path) -> dict[str, object]:
    """Host ``h``'s compose file as plain data, as written into ``out_dir`` (its folder)."""
    build, mounts = build_and_mounts(spec.base, out_dir.resolve())
    commands = host_commands(spec, h)
    local_radios = [n for n in commands if n.startswith("radio")]
    # The other hosts' routers dial this one: its port is published on the host.
    ports = [f"{spec.router_port}:{spec.router_port}"]

    def secrets_of(name: str) -> list[str]:
        return host_secrets(spec, h, name)

    services = {
        name: service_entry(
            name, argv, build, mounts, secrets_of(name), ports=ports, radios=local_radios
        )
        for name, argv in commands.items()
    }
    doc: dict[str, object] = {"services": services}
    if h == 0:
        doc["volumes"] = {RECORDINGS_VOLUME: {}}
    doc["secrets"] = secrets_section(list(services), secrets_of)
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
            compose = folder / COMPOSE_FILE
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
