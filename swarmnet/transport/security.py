"""Who may say what on a run's key space: identities, and the router's access-control policy.

Every process of a run connects as its own user (Zenoh ``transport/auth/usrpwd``) with its own
Zenoh id; the router refuses a session without valid credentials and applies a default-deny
``access_control`` policy built here from the run's keys (``docs/security.md``):

=============  ==========================================  ===================================
user           may put                                     receives
=============  ==========================================  ===================================
``uav<k>``     its ``tx/odom``, ``truth``, ``stats``,      its ``rx``, the ``clock``
               ``clock/ack``; its liveliness token
``radio``      every ``uav*/rx``, ``radio/stats``,         every ``uav*/tx/odom``, ``clock``,
               ``events``, the start ``clock`` tick        ``radio/ctl``; liveliness
``recorder``   its service token                           everything of the run
``clock``      ``clock`` ticks, ``events``; its token      everything of the run
               (the lockstep authority: ``swarm clock``,
               or the launcher of ``swarm run``)
``monitor``    nothing                                     everything of the run (``swarm dash``)
``controller`` ``radio/ctl``, ``fault/ctl``                ``events``; liveliness
``router<r>``  everything of the run (forwarding)          everything of the run (forwarding)
=============  ==========================================  ===================================

``router<r>`` users exist only in a router mesh (``swarm run --routers R`` with R > 1,
``swarm compose --hosts H``, ``docs/scale-out.md``): each router presents its identity when it
connects to the others, and each router forwards what its own clients were allowed to say.
Measured on zenoh 1.10.2: on a router-to-router link the access control matches a subject by
its Zenoh id but never by its usrpwd user name (a subject naming the router's user blocked
every message between the routers), so a router's subject is its Zenoh id alone; the usrpwd
dictionary still refuses a router that cannot present a password.

A subject is a username *and* a Zenoh id: a second session presenting UAV 3's password under
another id matches no subject and may do nothing; one presenting UAV 3's id too is refused by
the router while the real UAV 3 is connected (measured on zenoh 1.10.2:
``tests/security/test_access_control.py``).

Facts this is built on (zenoh 1.10.2, a router opened from Python; DESIGN §8): a receiver
needs the *egress* ``put`` permission on the keys it subscribes to, besides the ingress
``declare_subscriber``; rules are the product of their messages and flows, so reading and
writing are separate rules; liveliness has its own message kinds; ``uav$*`` matches the UAV
chunks and not ``radio``.

Pure: this module builds configuration values, it does no I/O (``swarmnet.runtime.credentials``
writes and reads the files).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from swarmnet.transport import keys

UAV_PREFIX = "uav"
SERVICE_USERS = ("radio", "recorder", "clock", "monitor", "controller")
"""The users of a run besides its UAVs."""
SERVICE_TOKENS = {"radio": "radio", "recorder": "record", "clock": "clock"}
"""The liveliness token name (``keys.service_alive``) each service user may declare."""
ROUTER_PREFIX = "router"
ROUTER_MESSAGES = (
    "put", "delete", "declare_subscriber", "declare_queryable", "query", "reply",
    "liveliness_token", "declare_liveliness_subscriber", "liveliness_query",
)  # fmt: skip
"""What a router of a mesh forwards to another (both flows, on the run's keys only)."""


def router_users(routers: int) -> tuple[str, ...]:
    """The router users of a mesh of ``routers`` routers (none for a single router)."""
    return tuple(f"{ROUTER_PREFIX}{r}" for r in range(routers)) if routers > 1 else ()


def is_router_user(user: str) -> bool:
    """``router<r>``: a router of a mesh."""
    rest = user[len(ROUTER_PREFIX) :]
    return user.startswith(ROUTER_PREFIX) and rest.isdigit() and str(int(rest)) == rest


def uav_user(uav: int) -> str:
    """The user name of UAV ``uav`` (``uav<id>``, as its key chunk)."""
    return keys.uav_chunk(uav)


def users_of(uav_ids: Iterable[int], routers: int = 1) -> tuple[str, ...]:
    """Every user of a run with these UAVs: the UAVs first, then the services (and the
    routers of a mesh of ``routers``)."""
    return (*(uav_user(u) for u in uav_ids), *SERVICE_USERS, *router_users(routers))


@dataclass(frozen=True)
class TlsFiles:
    """PEM texts for mutual TLS (``swarm compose``): the CA, this side's certificate and key."""

    ca: str
    cert: str
    key: str


@dataclass(frozen=True)
class Identity:
    """One process's credentials: its user, password and Zenoh id (and TLS material)."""

    run: str
    user: str
    password: str
    zid: str
    """Hex Zenoh id the session must use; the policy's subject names it."""
    tls: TlsFiles | None = None

    def __post_init__(self) -> None:
        keys.check_run(self.run)
        if not self.user or ":" in self.user or "\n" in self.user:
            raise ValueError(f"user must be non-empty, without ':' or newline, got {self.user!r}")
        if not self.password or "\n" in self.password:
            raise ValueError("password must be non-empty and on one line")
        if not (0 < len(self.zid) <= 32 and all(c in "0123456789abcdef" for c in self.zid)):
            raise ValueError(f"zid must be 1..32 lowercase hex digits, got {self.zid!r}")

    def client_config(self) -> dict[str, str]:
        """``ZenohBus(extra=...)`` entries that make a client session present this identity."""
        out = {
            "id": json.dumps(self.zid),
            "transport/auth/usrpwd/user": json.dumps(self.user),
            "transport/auth/usrpwd/password": json.dumps(self.password),
        }
        if self.tls is not None:
            out.update(_tls_config(self.tls, "connect"))
        return out


def _b64(pem: str) -> str:
    import base64

    return json.dumps(base64.b64encode(pem.encode()).decode())


def _tls_config(tls: TlsFiles, side: str) -> dict[str, str]:
    return {
        "transport/link/tls/root_ca_certificate_base64": _b64(tls.ca),
        f"transport/link/tls/{side}_certificate_base64": _b64(tls.cert),
        f"transport/link/tls/{side}_private_key_base64": _b64(tls.key),
        "transport/link/tls/enable_mtls": "true",
    }


def router_config(
    dictionary_file: str, policy: Mapping[str, Any], tls: TlsFiles | None = None
) -> dict[str, str]:
    """``ZenohBus(extra=...)`` entries of a router that authenticates and enforces ``policy``."""
    out = {
        "transport/auth/usrpwd/dictionary_file": json.dumps(dictionary_file),
        "access_control": json.dumps(policy),
    }
    if tls is not None:
        out.update(_tls_config(tls, "listen"))
    return out


# ----------------------------------------------------------------------------- the policy


def _rule(rule_id: str, messages: Sequence[str], flow: str, key_exprs: Sequence[str]) -> Any:
    return {
        "id": rule_id,
        "messages": list(messages),
        "flows": [flow],
        "permission": "allow",
        "key_exprs": sorted(set(key_exprs)),
    }


def _rules(user: str, run_keys: str, *, put: Sequence[str] = (), read: Sequence[str] = (),
           token: Sequence[str] = (), watch: Sequence[str] = ()) -> list[Any]:  # fmt: skip
    """A user's rules: ``put`` keys it may publish, ``read`` keys it may subscribe to and be
    sent, ``token`` liveliness tokens it may declare, ``watch`` tokens it may watch."""
    out = []
    if put:
        out.append(_rule(f"{user}:put", ["put"], "ingress", put))
        # A declared publisher sends only while it knows of a matching subscriber (Zenoh's
        # write-side filtering), and it learns of them from the subscriber declarations the
        # router forwards; without these every put after the first is dropped at the source.
        # The rule must include the *subscription's* key expression (``swarm/<run>/**`` of
        # the recorder), so it covers the run: a publisher learns which key expressions are
        # subscribed to, nothing more.
        out.append(_rule(f"{user}:subscribers", ["declare_subscriber"], "egress", [run_keys]))
    if read:
        out.append(_rule(f"{user}:sub", ["declare_subscriber"], "ingress", read))
        out.append(_rule(f"{user}:recv", ["put"], "egress", read))
    if token:
        out.append(_rule(f"{user}:token", ["liveliness_token"], "ingress", token))
    if watch:
        out.append(
            _rule(
                f"{user}:watch",
                ["declare_liveliness_subscriber", "liveliness_query"],
                "ingress",
                watch,
            )  # fmt: skip
        )
        out.append(_rule(f"{user}:seen", ["liveliness_token", "reply"], "egress", watch))
    return out


def fault_ctl(run: str) -> str:
    """Where ``swarm fault`` sends its requests (the launcher listens)."""
    return f"{keys.ROOT}/{keys.check_run(run)}/fault/ctl"


def user_rules(run: str, user: str) -> list[Any]:
    """The rules of one user of ``run`` (``ValueError`` for an unknown user)."""
    root = f"{keys.ROOT}/{keys.check_run(run)}"
    everything, every_token = f"{root}/**", f"{keys.ALIVE_ROOT}/{run}/**"
    uav = keys.parse_uav(f"{root}/{user}")
    if uav is not None and user == uav_user(uav):
        return _rules(
            user,
            everything,
            put=[
                keys.tx_odom(run, uav),
                keys.truth(run, uav),
                keys.uav_stats(run, uav),
                keys.clock_ack(run, uav),
            ],  # fmt: skip
            read=[keys.rx(run, uav), keys.clock(run)],
            token=[keys.alive(run, uav)],
        )
    token = [keys.service_alive(run, SERVICE_TOKENS[user])] if user in SERVICE_TOKENS else []
    if is_router_user(user):
        return [
            _rule(f"{user}:{flow}", ROUTER_MESSAGES, flow, [everything, every_token])
            for flow in ("ingress", "egress")
        ]
    if user == "radio":
        # A sharded radio (``--radio-shards``): shard k declares ``radio<k>`` and puts its
        # counters on ``radio/stats/<k>``.
        token = [f"{keys.ALIVE_ROOT}/{keys.check_run(run)}/svc/radio$*/alive"]
        return _rules(
            user,
            everything,
            put=[
                f"{root}/{keys.UAV_CHUNKS}/rx",
                keys.all_radio_stats(run),
                keys.events(run),
                keys.clock(run),
            ],  # fmt: skip
            read=[keys.all_tx_odom(run), keys.clock(run), keys.radio_ctl(run)],
            token=token,
            watch=[every_token],
        )
    if user == "recorder":
        return _rules(user, everything, read=[everything], token=token, watch=[every_token])
    if user == "clock":
        return _rules(
            user,
            everything,
            put=[keys.clock(run), keys.events(run)],
            read=[everything],
            token=token,
            watch=[every_token],
        )
    if user == "monitor":
        return _rules(user, everything, read=[everything], watch=[every_token])
    if user == "controller":
        return _rules(
            user,
            everything,
            put=[keys.radio_ctl(run), fault_ctl(run)],
            read=[keys.events(run)],
            watch=[every_token],
        )
    raise ValueError(f"unknown user {user!r} (known: uav<K>, {', '.join(SERVICE_USERS)})")


def access_policy(
    run: str,
    zids: Mapping[str, str],
    *,
    cert_common_names: bool = False,
    more_zids: Mapping[str, Sequence[str]] | None = None,
) -> dict[str, Any]:
    """The router's ``access_control`` for ``run``: default deny, one subject per user.

    ``zids`` maps each user to the Zenoh id its session must present; ``more_zids`` gives a
    user further ids, one per further process of that user (the shards of a sharded radio:
    a router refuses a second session under an id already connected). With
    ``cert_common_names`` (mutual TLS) the subject also requires a client certificate whose
    common name is the user.
    """
    rules: list[Any] = []
    subjects: list[Any] = []
    policies: list[Any] = []
    for user, zid in zids.items():
        own = user_rules(run, user)
        rules.extend(own)
        every_zid = [zid, *(more_zids or {}).get(user, ())]
        subject: dict[str, Any] = {"id": user, "usernames": [user], "zids": every_zid}
        if is_router_user(user):
            subject = {"id": user, "zids": every_zid}  # see the module docstring
        elif cert_common_names:
            subject["cert_common_names"] = [user]
        subjects.append(subject)
        policies.append({"rules": [r["id"] for r in own], "subjects": [user]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
