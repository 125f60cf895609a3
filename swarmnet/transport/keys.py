"""Key expressions of DESIGN §4, as functions, so no module spells a key by hand.

``<run>`` isolates concurrent runs (like a ROS domain id); ``<uav>`` is the chunk ``uav<id>``
(``uav0``, ``uav12``; no leading zeros), which keeps UAV chunks apart from the infrastructure
chunks at the same depth (``radio``, ``clock``)::

    swarm/<run>/<uav>/tx/odom      UAV -> radio (TxFrame)
    swarm/<run>/<uav>/rx           radio -> UAV, one batch per emulator tick (RxBatch)
    swarm/<run>/<uav>/truth        ground truth for dashboard/recorder (TruthState)
    swarm/<run>/<uav>/clock/ack    lockstep acknowledgement (ClockAck)
    swarm/<run>/radio/stats        radio counters (shard k of a sharded radio: radio/stats/<k>)
    swarm/<run>/radio/ctl          radio control (partitions, loss changes)
    swarm/<run>/clock              lockstep ticks (ClockTick)
    @swarm/<run>/<uav>/alive       liveliness token of a UAV process

Added by the distributed runtime (``docs/runtime.md``)::

    swarm/<run>/<uav>/stats        a UAV process's timing report (UavStats)
    swarm/<run>/events             launcher events: UAV lost, dropped (RunEvent)
    @swarm/<run>/svc/<name>/alive  liveliness token of an infrastructure process (radio, record)

``clock/ack`` is our addition to the DESIGN list: acknowledgements need a per-UAV key so that
``check_sender`` can hold each UAV to its own id. Service tokens sit one chunk deeper than UAV
tokens, so ``all_alive`` (``@swarm/<run>/uav$*/alive``) never matches them.
"""

from __future__ import annotations

import re

from swarmnet.transport.messages import MAX_UAV_ID

ROOT = "swarm"
ALIVE_ROOT = "@swarm"
"""Liveliness keys live under ``@swarm``: a leading ``@`` chunk is never matched by ``**``
in Zenoh, so ``swarm/**`` data subscribers do not see liveliness traffic."""

_RUN_RE = re.compile(r"[A-Za-z0-9_.\-]+")
_UAV_RE = re.compile(r"uav(0|[1-9][0-9]*)")


def check_run(run: str) -> str:
    """``run`` if it is a valid run id (one chunk of letters, digits, ``_.-``); else ValueError."""
    if not _RUN_RE.fullmatch(run):
        raise ValueError(f"run id must be one chunk of [A-Za-z0-9_.-], got {run!r}")
    return run


def uav_chunk(uav: int) -> str:
    """The key chunk of UAV ``uav``: ``uav<id>``."""
    if type(uav) is not int or not 0 <= uav <= MAX_UAV_ID:
        raise ValueError(f"uav id must be an int in 0..{MAX_UAV_ID}, got {uav!r}")
    return f"uav{uav}"


def tx_odom(run: str, uav: int) -> str:
    """Key of UAV ``uav``'s broadcasts (to the radio)."""
    return f"{ROOT}/{check_run(run)}/{uav_chunk(uav)}/tx/odom"


def rx(run: str, uav: int) -> str:
    """Key of the radio's batches for UAV ``uav``."""
    return f"{ROOT}/{check_run(run)}/{uav_chunk(uav)}/rx"


def truth(run: str, uav: int) -> str:
    """Key of UAV ``uav``'s true state (to the recorder, the launcher, the dashboard)."""
    return f"{ROOT}/{check_run(run)}/{uav_chunk(uav)}/truth"


def clock_ack(run: str, uav: int) -> str:
    """Key of UAV ``uav``'s lockstep acks."""
    return f"{ROOT}/{check_run(run)}/{uav_chunk(uav)}/clock/ack"


def radio_stats(run: str, shard: int | None = None) -> str:
    """Key of the radio's counters; ``shard`` k of a sharded radio: ``radio/stats/<k>``."""
    base = f"{ROOT}/{check_run(run)}/radio/stats"
    if shard is None:
        return base
    if type(shard) is not int or shard < 0:
        raise ValueError(f"shard must be an int >= 0, got {shard!r}")
    return f"{base}/{shard}"


def all_radio_stats(run: str) -> str:
    """Every radio shard's counters (``radio/stats`` and ``radio/stats/<k>``)."""
    return f"{radio_stats(run)}/**"


def radio_shard_of(key: str) -> int | None:
    """The shard of a ``radio_stats`` key (0 for the unsharded key), ``None`` for another key."""
    chunks = key.split("/")
    if len(chunks) < 4 or chunks[0] != ROOT or chunks[2:4] != ["radio", "stats"]:
        return None
    if len(chunks) == 4:
        return 0
    tail = chunks[4]
    if len(chunks) == 5 and tail.isdigit() and str(int(tail)) == tail:
        return int(tail)
    return None


def radio_ctl(run: str) -> str:
    """Key of live radio control messages (``swarm radio ctl``)."""
    return f"{ROOT}/{check_run(run)}/radio/ctl"


def clock(run: str) -> str:
    """Key of the clock ticks."""
    return f"{ROOT}/{check_run(run)}/clock"


def alive(run: str, uav: int) -> str:
    """Liveliness key of UAV ``uav``."""
    return f"{ALIVE_ROOT}/{check_run(run)}/{uav_chunk(uav)}/alive"


def uav_stats(run: str, uav: int) -> str:
    """Key of UAV ``uav``'s loop statistics."""
    return f"{ROOT}/{check_run(run)}/{uav_chunk(uav)}/stats"


def events(run: str) -> str:
    """Key of the run's events."""
    return f"{ROOT}/{check_run(run)}/events"


_SERVICE_RE = re.compile(r"[a-z][a-z0-9_\-]*")


def service_alive(run: str, name: str) -> str:
    """Liveliness key of an infrastructure process (``radio``, ``record``)."""
    if not _SERVICE_RE.fullmatch(name):
        raise ValueError(f"service name must match [a-z][a-z0-9_-]*, got {name!r}")
    return f"{ALIVE_ROOT}/{check_run(run)}/svc/{name}/alive"


# Subscription patterns (wildcards) for the many-to-one consumers. ``uav$*`` (a chunk that
# starts with ``uav``) and not ``*``: ``*/stats`` also matched ``radio/stats``, ~40 kind rejects
# in every clean run, and a router's access control admits a subscription only if the rule's
# key expression includes it (zenoh 1.10.2: ``*/tx/odom`` is refused under ``uav$*/tx/odom``).
UAV_CHUNKS = "uav$*"


def all_tx_odom(run: str) -> str:
    """What the radio subscribes to: every UAV's broadcast."""
    return f"{ROOT}/{check_run(run)}/{UAV_CHUNKS}/tx/odom"


def all_truth(run: str) -> str:
    """What the dashboard and the recorder subscribe to."""
    return f"{ROOT}/{check_run(run)}/{UAV_CHUNKS}/truth"


def all_clock_acks(run: str) -> str:
    """Key expression of every UAV's acks."""
    return f"{ROOT}/{check_run(run)}/{UAV_CHUNKS}/clock/ack"


def all_alive(run: str) -> str:
    """Key expression of every UAV's liveliness token."""
    return f"{ALIVE_ROOT}/{check_run(run)}/{UAV_CHUNKS}/alive"


def all_uav_stats(run: str) -> str:
    """Key expression of every UAV's statistics."""
    return f"{ROOT}/{check_run(run)}/{UAV_CHUNKS}/stats"


def all_service_alive(run: str) -> str:
    """Key expression of every service's liveliness token."""
    return f"{ALIVE_ROOT}/{check_run(run)}/svc/*/alive"


def parse_service(key: str) -> str | None:
    """The service name of a ``service_alive`` key, ``None`` for any other key."""
    chunks = key.split("/")
    if len(chunks) != 5 or chunks[0] != ALIVE_ROOT or chunks[2] != "svc" or chunks[4] != "alive":
        return None
    return chunks[3] if _SERVICE_RE.fullmatch(chunks[3]) else None


def parse_uav(key: str) -> int | None:
    """The UAV id in ``key``'s uav chunk (``swarm/<run>/uav<id>/...`` or the ``@swarm`` form).

    ``None`` when the key has no uav chunk (``swarm/<run>/clock``, ``swarm/<run>/radio/...``)
    or is not a swarm key at all.
    """
    chunks = key.split("/")
    if len(chunks) < 3 or chunks[0] not in (ROOT, ALIVE_ROOT):
        return None
    m = _UAV_RE.fullmatch(chunks[2])
    if m is None:
        return None
    uav = int(m.group(1))
    return uav if uav <= MAX_UAV_ID else None


def token_name(key: str) -> str | None:
    """Who a liveliness token belongs to: ``uav<id>`` for a UAV's, the service name for a
    service's, ``None`` for any other key."""
    uav = parse_uav(key)
    return uav_chunk(uav) if uav is not None else parse_service(key)


def parse_run(key: str) -> str | None:
    """The run id of a swarm key, ``None`` if ``key`` is not under ``swarm/`` or ``@swarm/``."""
    chunks = key.split("/")
    if len(chunks) < 2 or chunks[0] not in (ROOT, ALIVE_ROOT):
        return None
    return chunks[1] if _RUN_RE.fullmatch(chunks[1]) else None
