"""What ``swarm run`` starts and where: its options, the routers, the radio shards, and the
command line of every child.

One router (``routers=1``, the default) is today's hub: every process a client of it. A *mesh*
(``routers`` R > 1, ``docs/scale-out.md``) is R routers on loopback ports, each listing the
others as connect endpoints (so any of them, restarted, finds the rest again, and a link
lost one way is redialled from the other side); the i-th UAV of the scenario is a client of
router ``i mod R``. A *sharded radio* (``radio_shards`` K > 1) is K radio processes; shard k
decides and delivers for the i-th UAVs with ``i mod K == k`` and is a client of router
``k mod R``: with K = R each shard sits on the router of exactly the UAVs it delivers to, so
the receivers' batches (the bulk of the traffic) never cross between routers, only the
broadcasts (one frame per UAV per loop) do. The launcher (the lockstep clock) and the
recorder are clients of router 0: they hear every UAV either way, and keeping them together
with shard 0 (the realtime start authority) keeps the start-up on one router.

Names: ``router`` and ``radio`` with one of each (fault targets, log files and service
tokens as before), ``router<r>`` and ``radio<k>`` in a mesh or a sharded radio.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from swarmnet.runtime.credentials import RunSecurity
from swarmnet.runtime.radio_config import shard_token

ClockMode = Literal["realtime", "lockstep"]
MAX_ROUTERS = 64
"""More routers than this on one machine is a mistake, not a layout."""


@dataclass(frozen=True)
class LaunchOptions:
    """How ``swarm run`` runs a scenario (its command-line options)."""

    scenario_args: tuple[str, ...]
    """``SCENARIO [--seed N ...]``: handed unchanged to every child, so all load one scenario."""
    clock: ClockMode = "realtime"
    out: Path | None = None
    headless: bool = True
    run_id: str | None = None
    lockstep_timeout_s: float = 2.0
    """Lockstep: a UAV silent this long on one tick is declared dead."""
    radio_rate_hz: float = 100.0
    secure: bool = True
    """Per-process credentials and router access control (``docs/security.md``); False is
    ``swarm run --insecure``."""
    foxglove: str | None = None
    """``HOST:PORT`` of the live Foxglove view, served by the recorder process."""
    routers: int = 1
    """Zenoh routers of the run, connected as a mesh (see the module docstring)."""
    radio_shards: int = 1
    """Radio processes, each deciding for its share of receivers."""


def check_layout(routers: int, radio_shards: int, uavs: int) -> None:
    """``ValueError`` naming the option if the layout is impossible for ``uavs`` UAVs."""
    if not 1 <= routers <= MAX_ROUTERS:
        raise ValueError(f"--routers: must be in 1..{MAX_ROUTERS}, got {routers}")
    if routers > uavs:
        raise ValueError(f"--routers: at most one router per UAV ({uavs}), got {routers}")
    if not 1 <= radio_shards <= uavs:
        raise ValueError(
            f"--radio-shards: must be in 1..{uavs} (one shard per UAV at most), got {radio_shards}"
        )


@dataclass(frozen=True)
class RunLayout:
    """The processes of one run and how they connect (``endpoints[r]``: router r's)."""

    run_id: str
    uav_ids: tuple[int, ...]
    endpoints: tuple[str, ...]
    options: LaunchOptions
    security: RunSecurity
    launcher_pid: int = 0

    def __post_init__(self) -> None:
        check_layout(len(self.endpoints), self.options.radio_shards, len(self.uav_ids))

    @property
    def routers(self) -> int:
        """How many routers (R)."""
        return len(self.endpoints)

    @property
    def shards(self) -> int:
        """How many radio shards (K)."""
        return self.options.radio_shards

    def router_name(self, r: int) -> str:
        """Router ``r``'s child name and fault target."""
        return "router" if self.routers == 1 else f"router{r}"

    def radio_name(self, k: int) -> str:
        """Radio shard ``k``'s child name, fault target and token."""
        return shard_token(k, self.shards)

    @property
    def router_names(self) -> tuple[str, ...]:
        """Every router's name, router 0 first."""
        return tuple(self.router_name(r) for r in range(self.routers))

    @property
    def radio_names(self) -> tuple[str, ...]:
        """Every radio shard's name, shard 0 first."""
        return tuple(self.radio_name(k) for k in range(self.shards))

    def router_of_uav(self, uid: int) -> int:
        """The router UAV ``uid`` is a client of: its index in the scenario mod R."""
        return self.uav_ids.index(uid) % self.routers

    def uav_endpoint(self, uid: int) -> str:
        """The endpoint UAV ``uid`` connects to."""
        return self.endpoints[self.router_of_uav(uid)]

    def service_endpoint(self, name: str) -> str:
        """Radio shard k: router ``k mod R``; everything else: router 0."""
        if name in self.radio_names:
            return self.endpoints[self.radio_names.index(name) % self.routers]
        return self.endpoints[0]

    # ------------------------------------------------------------------ command lines

    def _link(self, endpoint: str) -> list[str]:
        pid = self.launcher_pid or os.getpid()
        return ["--connect", endpoint, "--run", self.run_id, "--watch-pid", str(pid)]

    def service_args(self, name: str, *, epoch: float | None = None) -> list[str]:
        """The command line of service ``name`` (a router, a radio shard or ``record``);
        ``epoch``: a restarted radio keeps the run's timeline."""
        opts = self.options
        pid = self.launcher_pid or os.getpid()
        if name in self.router_names:
            r = self.router_names.index(name)
            others = [e for i, e in enumerate(self.endpoints) if i != r]
            args = ["router", "--listen", self.endpoints[r], "--watch-pid", str(pid)]
            for endpoint in others:
                args += ["--connect", endpoint]
            return args + self.security.router_args(name if self.routers > 1 else None)
        scen = list(opts.scenario_args)
        link = self._link(self.service_endpoint(name))
        if name == "record":
            args = ["record", *scen, *link, *self.security.child_args("recorder")]
            args += ["--clock", opts.clock]
            args += [] if opts.out is None else ["--out", str(opts.out)]
            return args + ([] if opts.foxglove is None else ["--foxglove", opts.foxglove])
        if name not in self.radio_names:
            raise ValueError(f"no service {name!r} in this run")
        k = self.radio_names.index(name)
        args = ["radio", *scen, *link, *self.security.child_args("radio", k)]
        args += ["--clock", opts.clock]
        args += ["--rate", f"{opts.radio_rate_hz:g}"]
        if self.shards > 1:
            args += ["--shard", str(k), "--shards", str(self.shards)]
        if epoch is not None:
            args += ["--epoch", repr(epoch)]
        elif k == 0:
            # The start authority waits for the other shards and the recorder.
            awaited = list(self.radio_names[1:])
            if opts.out is not None or opts.foxglove is not None:
                awaited.append("record")
            for service in awaited:
                args += ["--await-service", service]
        return args

    def uav_args(self, uid: int) -> list[str]:
        """The command line of UAV ``uid``'s process."""
        opts = self.options
        return [
            "uav",
            *opts.scenario_args,
            "--id",
            str(uid),
            *self._link(self.uav_endpoint(uid)),
            *self.security.child_args(f"uav{uid}"),
            "--clock",
            opts.clock,
        ]
