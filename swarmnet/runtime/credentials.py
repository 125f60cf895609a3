"""A run's credentials on disk: written once by whoever starts the run, read by each process.

A *credentials directory* (mode 0700; every file 0600) holds::

    users.txt        the router's usrpwd dictionary, one ``user:password`` line per user
    acl.json         the router's access_control policy (``swarmnet.transport.security``)
    <user>.json      one identity per process: run, user, password, Zenoh id (and TLS PEMs)

``swarm run`` writes one per run under ``run_dir(run)`` (``$XDG_RUNTIME_DIR`` or the temp
directory, in a ``swarmnet-<uid>`` folder only this user may enter), hands the router the
directory and every child its own ``<user>.json``, and removes it when the run ends. Commands
attached to a running run (``swarm dash``, ``swarm radio ctl``, ``swarm fault``) find their
identity there by run id, so they work without options; ``swarm compose`` writes the same
files as compose secrets. Passwords never appear on a command line (``ps`` shows those to
every user of the machine), only file paths do.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import stat
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from swarmnet.errors import ConfigError
from swarmnet.transport import security
from swarmnet.transport.security import Identity, TlsFiles

USERS_FILE = "users.txt"
ACL_FILE = "acl.json"
ROUTER_TLS_FILE = "router-tls.json"
"""Mutual TLS material of the router (only when ``swarm compose`` generated certificates)."""


def identity_file(user: str, process: int = 0) -> str:
    """The file name of ``user``'s identity in a credentials directory: ``<user>.json``;
    process k > 0 of a user with several (radio shard k): ``<user>.<k>.json``."""
    return f"{user}.json" if process == 0 else f"{user}.{process}.json"


def runs_root() -> Path:
    """The per-user folder that holds the credentials of this user's local runs."""
    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / f"swarmnet-{os.getuid()}"


def run_dir(run: str) -> Path:
    """Where ``swarm run`` keeps the credentials of run ``run``."""
    from swarmnet.transport.keys import check_run

    return runs_root() / check_run(run)


def _private_dir(path: Path) -> None:
    """Create ``path`` (0700) or check an existing one is ours and closed to others.

    In a shared temp directory another user could have planted the folder (or a link) first;
    we refuse to write secrets into anything we do not own alone.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    path.mkdir(mode=0o700, exist_ok=True)
    st = path.lstat()
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
        raise ConfigError(f"credentials: {path} is not a directory owned by this user")
    if st.st_mode & 0o077:
        os.chmod(path, 0o700)


def _write_private(path: Path, text: str) -> None:
    """Write ``text`` to a new file that is 0600 from the start (no window at 0644)."""
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


def _new_zid() -> str:
    # 16 random bytes, the size of a Zenoh id; a zero first digit is avoided so the text form
    # round-trips through Zenoh unchanged.
    return secrets.choice("123456789abcdef") + secrets.token_hex(16)[1:]


@dataclass(frozen=True)
class RunCredentials:
    """The credentials directory of one run."""

    directory: Path
    run: str

    def identity_path(self, user: str, process: int = 0) -> Path:
        """Where ``user``'s identity file (of its ``process``-th process) is in this directory."""
        return self.directory / identity_file(user, process)

    def identity(self, user: str) -> Identity:
        """``user``'s identity, read from this directory."""
        return load_identity(self.identity_path(user))

    @property
    def users_path(self) -> Path:
        """The router's user/password file (``users.txt``) of this run."""
        return self.directory / USERS_FILE

    @property
    def acl_path(self) -> Path:
        """The router's access-control rules (``acl.json``) of this run."""
        return self.directory / ACL_FILE

    def remove(self) -> None:
        """Delete the directory and every secret in it (what is already gone is ignored)."""
        shutil.rmtree(self.directory, ignore_errors=True)


def create_run_credentials(
    directory: Path,
    run: str,
    uav_ids: Iterable[int],
    *,
    tls: dict[str, TlsFiles] | None = None,
    router_tls: TlsFiles | None = None,
    routers: int = 1,
    radio_shards: int = 1,
) -> RunCredentials:
    """Write a fresh credentials directory for ``run`` (new passwords and ids every time).

    ``tls`` maps users to their certificates (mutual TLS, ``swarm compose``); the policy then
    also requires each client certificate's common name to be its user. ``routers`` > 1 (a
    router mesh): one identity ``router<r>.json`` per router, which it presents to the others.
    ``radio_shards`` K > 1: the radio user gets K Zenoh ids, shard k's in ``radio.<k>.json``
    (same password), since a router refuses a second session under a connected id.
    """
    _private_dir(directory)
    users = security.users_of(uav_ids, routers)
    idents = [
        Identity(run, user, secrets.token_urlsafe(24), _new_zid(), (tls or {}).get(user))
        for user in users
    ]
    _write_private(directory / USERS_FILE, "".join(f"{i.user}:{i.password}\n" for i in idents))
    radio = next(i for i in idents if i.user == "radio")
    shards = [replace(radio, zid=_new_zid()) for _ in range(1, radio_shards)]
    policy = security.access_policy(
        run,
        {i.user: i.zid for i in idents},
        cert_common_names=tls is not None,
        more_zids={"radio": [i.zid for i in shards]},
    )
    _write_private(directory / ACL_FILE, json.dumps(policy, indent=1) + "\n")
    for ident in idents:
        _write_private(directory / identity_file(ident.user), _identity_json(ident))
    for k, ident in enumerate(shards, start=1):
        _write_private(directory / identity_file("radio", k), _identity_json(ident))
    if router_tls is not None:
        _write_private(directory / ROUTER_TLS_FILE, json.dumps(_tls_json(router_tls)) + "\n")
    return RunCredentials(directory, run)


def _tls_json(tls: TlsFiles) -> dict[str, str]:
    return {"ca": tls.ca, "cert": tls.cert, "key": tls.key}


def _identity_json(ident: Identity) -> str:
    data: dict[str, Any] = {
        "run": ident.run, "user": ident.user, "password": ident.password, "zid": ident.zid,
    }  # fmt: skip
    if ident.tls is not None:
        data["tls"] = _tls_json(ident.tls)
    return json.dumps(data, indent=1) + "\n"


def _read_json(path: Path, what: str) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{what}: no such file {path}") from None
    except (OSError, ValueError) as e:
        raise ConfigError(f"{what}: cannot read {path}: {e}") from None


def _tls_of(data: Any, path: Path) -> TlsFiles | None:
    if data is None:
        return None
    try:
        return TlsFiles(str(data["ca"]), str(data["cert"]), str(data["key"]))
    except (KeyError, TypeError):
        raise ConfigError(f"credentials: {path}: tls needs ca, cert and key") from None


def load_identity(path: Path) -> Identity:
    """The identity in ``path`` (``ConfigError`` naming the file if it is missing or bad)."""
    data = _read_json(path, "--credentials")
    try:
        return Identity(
            str(data["run"]), str(data["user"]), str(data["password"]), str(data["zid"]),
            _tls_of(data.get("tls"), path),
        )  # fmt: skip
    except (KeyError, TypeError, AttributeError):
        raise ConfigError(f"--credentials: {path}: needs run, user, password and zid") from None
    except ValueError as e:
        raise ConfigError(f"--credentials: {path}: {e}") from None


def router_files(directory: Path) -> tuple[Path, Any, TlsFiles | None]:
    """The router's dictionary path, policy and (optional) TLS material in ``directory``."""
    users = directory / USERS_FILE
    if not users.is_file():
        raise ConfigError(f"--credentials: no {USERS_FILE} in {directory}")
    policy = _read_json(directory / ACL_FILE, "--credentials")
    tls_path = directory / ROUTER_TLS_FILE
    tls = _tls_of(_read_json(tls_path, "--credentials"), tls_path) if tls_path.exists() else None
    return users, policy, tls


def find_identity(run: str, user: str, given: Path | None) -> Identity:
    """The identity a command presents: ``given`` (a file, or a credentials directory in which
    ``<user>.json`` is taken), else the one ``swarm run`` wrote for ``run``.

    ``ConfigError`` says where it looked and what to pass instead.
    """
    if given is not None:
        path = given / identity_file(user) if given.is_dir() else given
    else:
        path = run_dir(run) / identity_file(user)
        if not path.is_file():
            raise ConfigError(
                f"--credentials: no credentials of user {user!r} for run {run!r} in "
                f"{path.parent} (swarm run writes them there); pass --credentials FILE, "
                "or --insecure for a run without security"
            )
    ident = load_identity(path)
    if ident.run != run:
        raise ConfigError(f"--credentials: {path} is for run {ident.run!r}, not {run!r}")
    return ident


def controller_identity(run: str, given: Path | None = None) -> Identity:
    """The controller's identity of ``run`` (``swarm radio ctl``, ``swarm fault``)."""
    return find_identity(run, "controller", given)


@dataclass(frozen=True)
class RunSecurity:
    """What a launcher hands its children: ``--credentials`` paths, or ``--insecure``.

    ``credentials is None`` is a run without security (``swarm run --insecure``).
    """

    credentials: RunCredentials | None

    @classmethod
    def create(
        cls,
        run: str,
        uav_ids: Iterable[int],
        *,
        secure: bool = True,
        routers: int = 1,
        radio_shards: int = 1,
    ) -> RunSecurity:
        """Fresh credentials for ``run`` in ``run_dir(run)`` (nothing when not ``secure``);
        ``routers`` > 1: a router mesh, one identity per router; ``radio_shards``: one Zenoh
        id per radio shard."""
        if not secure:
            return cls(None)
        _private_dir(runs_root())  # the folder of every run's secrets: ours alone
        creds = create_run_credentials(
            run_dir(run), run, uav_ids, routers=routers, radio_shards=radio_shards
        )
        return cls(creds)

    def router_args(self, name: str | None = None) -> list[str]:
        """The router's options; ``name`` (``router<r>``): the identity it presents to the
        other routers of a mesh."""
        if self.credentials is None:
            return ["--insecure"]
        named = [] if name is None else ["--name", name]
        return ["--credentials", str(self.credentials.directory), *named]

    def child_args(self, user: str, process: int = 0) -> list[str]:
        """The options that make a child ``swarm`` command connect as ``user`` (its
        ``process``-th process: radio shard k)."""
        if self.credentials is None:
            return ["--insecure"]
        return ["--credentials", str(self.credentials.identity_path(user, process))]

    def client_config(self, user: str) -> dict[str, str]:
        """Zenoh config entries for a session opened in this process as ``user``."""
        if self.credentials is None:
            return {}
        return self.credentials.identity(user).client_config()

    def report(self) -> dict[str, Any]:
        """For ``runtime.json`` and ``metrics.json``: what protected this run."""
        on = self.credentials is not None
        return {"authentication": on, "access_control": on}

    def remove(self) -> None:
        """Delete the run's credentials, if it has any."""
        if self.credentials is not None:
            self.credentials.remove()
