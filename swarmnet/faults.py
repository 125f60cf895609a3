"""The fault schedule of a scenario (``[[faults]]``) and how infrastructure is supervised.

A scenario can ask the supervisor of its processes (the launcher of ``swarm run``) to inject
faults at set simulated times, so a robustness experiment is a file, not a hand at a terminal::

    [[faults]]
    t_s = 10.0
    action = "kill"        # kill | stop (SIGSTOP for duration_s, then SIGCONT) | restart | cpu_hog
    target = "radio"       # "uav<K>" | "radio" | "router" | "recorder" | "host" (cpu_hog only)
                           # "radio<k>" | "router<r>": one shard | one router of a mesh
    duration_s = 3.0       # stop, cpu_hog

    [supervision]
    max_restarts = 3       # per service (radio, recorder, router); 0: a dead service stays dead
    backoff_s = 0.5        # wait before the first restart, doubled for each further one

    [lost_link]            # a UAV that hears no radio batch (realtime runs)
    timeout_s = 1.5        # ... for this long marks itself deaf
    action = "hover"       # hover: hold position (obstacle avoidance on) | continue

``restart`` is a SIGTERM followed by a new process (services only: a UAV that dies stays
dead, it is a lost UAV). ``cpu_hog`` runs one busy process per core for ``duration_s``.
``swarm fault`` applies the same actions live (the launcher takes ``FaultRequest``s on
``swarm/<run>/fault/ctl``). This module is plain data and validation; the launcher's
``swarmnet.runtime.faults`` applies it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from swarmnet.errors import ConfigError
from swarmnet.toml_table import read_table

ACTIONS = ("kill", "stop", "restart", "cpu_hog")
SERVICES = ("radio", "router", "recorder")
"""Targets that are infrastructure: supervised, restarted after they die."""
OUTCOMES = ("survived", "recovered", "lost", "aborted")
"""``survived``: the target went on by itself; ``recovered``: it died and its restart is up;
``lost``: it is gone for good (a killed UAV, a service out of restarts); ``aborted``: the run
could not go on (a dead router)."""
MAX_DURATION_S = 3600.0
_UAV_RE = re.compile(r"uav(\d+)")
_ONE_OF_RE = re.compile(r"(radio|router)(0|[1-9][0-9]*)")
"""One radio shard or one router of a mesh; ``radio`` and ``router`` name them all."""


def is_service_target(target: str) -> bool:
    """``radio``, ``router``, ``recorder``, or one shard/router: ``radio<k>``, ``router<r>``."""
    return target in SERVICES or _ONE_OF_RE.fullmatch(target) is not None


_KEYS = {"t_s", "action", "target", "duration_s"}


@dataclass(frozen=True)
class FaultSpec:
    """One fault to inject at simulated time ``t_s``."""

    t_s: float
    action: str
    target: str
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.t_s < math.inf:
            raise ValueError(f"t_s: must be >= 0, got {self.t_s}")
        if self.action not in ACTIONS:
            raise ValueError(f"action: must be one of {', '.join(ACTIONS)}, got {self.action!r}")
        if self.action == "cpu_hog":
            if self.target != "host":
                raise ValueError(f"target: cpu_hog takes target 'host', got {self.target!r}")
        elif not is_service_target(self.target) and uav_of_target(self.target) is None:
            raise ValueError(
                f"target: must be uav<K>, {', '.join(SERVICES)}, radio<k>, router<r> (or host "
                f"for cpu_hog), got {self.target!r}"
            )
        if self.action == "restart" and not is_service_target(self.target):
            raise ValueError(
                f"target: restart takes {', '.join(SERVICES)} (a dead UAV stays dead), "
                f"got {self.target!r}"
            )
        timed = self.action in ("stop", "cpu_hog")
        if timed and not 0.0 < self.duration_s <= MAX_DURATION_S:
            raise ValueError(
                f"duration_s: {self.action} needs a duration in (0, {MAX_DURATION_S:g}] s, "
                f"got {self.duration_s}"
            )
        if not timed and self.duration_s != 0.0:
            raise ValueError(f"duration_s: only stop and cpu_hog take one, got {self.duration_s}")

    def describe(self) -> str:
        """One line for logs and events: ``kill uav3``, ``stop radio for 5 s``."""
        extra = f" for {self.duration_s:g} s" if self.duration_s else ""
        return f"{self.action} {self.target}{extra}"


@dataclass(frozen=True)
class SupervisionParams:
    """How the supervisor restarts a dead service (``[supervision]``)."""

    max_restarts: int = 3
    backoff_s: float = 0.5

    def __post_init__(self) -> None:
        if not 0 <= self.max_restarts <= 100:
            raise ValueError(f"max_restarts: must be in [0, 100], got {self.max_restarts}")
        if not 0.0 <= self.backoff_s <= 60.0:
            raise ValueError(f"backoff_s: must be in [0, 60], got {self.backoff_s}")

    def delay_s(self, attempt: int) -> float:
        """The wait before restart number ``attempt`` (1, 2, ...): doubling backoff."""
        return float(self.backoff_s * 2 ** (attempt - 1))


LOST_LINK_ACTIONS = ("hover", "continue")


@dataclass(frozen=True)
class LostLinkParams:
    """What a UAV does when the radio goes quiet (``[lost_link]``)."""

    timeout_s: float = 1.5
    """No radio batch (the radio sends each live UAV one at least every 0.25 s) for this long:
    the UAV is ``deaf``."""
    action: str = "hover"

    def __post_init__(self) -> None:
        if not 0.5 <= self.timeout_s <= 600.0:
            raise ValueError(f"timeout_s: must be in [0.5, 600], got {self.timeout_s}")
        if self.action not in LOST_LINK_ACTIONS:
            raise ValueError(
                f"action: must be one of {', '.join(LOST_LINK_ACTIONS)}, got {self.action!r}"
            )


def parse_lost_link(value: object) -> LostLinkParams:
    """The ``[lost_link]`` table as ``LostLinkParams`` (``ConfigError`` naming the key if bad)."""
    value = read_table(value, "lost_link", {"timeout_s", "action"})
    action = value.get("action", "hover")
    if not isinstance(action, str):
        raise ConfigError(f"lost_link.action: must be a string, got {action!r}")
    try:
        return LostLinkParams(_number(value.get("timeout_s", 1.5), "lost_link.timeout_s"), action)
    except ValueError as e:
        raise ConfigError(f"lost_link.{e}") from None


def uav_of_target(target: str) -> int | None:
    """``"uav3"`` -> 3; anything else -> ``None``."""
    match = _UAV_RE.fullmatch(target)
    return int(match.group(1)) if match else None


def parse_faults(value: object, uav_ids: Sequence[int]) -> tuple[FaultSpec, ...]:
    """The ``[[faults]]`` array of tables, checked and sorted by time (file order on ties)."""
    if not isinstance(value, list):
        raise ConfigError(f"faults: must be an array of tables [[faults]], got {value!r}")
    out = []
    for i, item in enumerate(value):
        path = f"faults.{i}"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{path}: must be a table, got {item!r}")
        unknown = sorted(set(item) - _KEYS)
        if unknown:
            known = ", ".join(sorted(_KEYS))
            raise ConfigError(f"{path}.{unknown[0]}: unknown key (known: {known})")
        for key in ("t_s", "action", "target"):
            if key not in item:
                raise ConfigError(f"{path}.{key}: required")
        spec = _build(item, path)
        uav = uav_of_target(spec.target)
        if uav is not None and uav not in uav_ids:
            raise ConfigError(f"{path}.target: no UAV {uav} in this scenario, got {spec.target!r}")
        out.append(spec)
    return tuple(sorted(out, key=lambda f: f.t_s))


def parse_supervision(value: object) -> SupervisionParams:
    """The ``[supervision]`` table as ``SupervisionParams`` (``ConfigError`` naming the key)."""
    value = read_table(value, "supervision", {"max_restarts", "backoff_s"})
    restarts = value.get("max_restarts", 3)
    if isinstance(restarts, bool) or not isinstance(restarts, int):
        raise ConfigError(f"supervision.max_restarts: must be an integer, got {restarts!r}")
    backoff = _number(value.get("backoff_s", 0.5), "supervision.backoff_s")
    try:
        return SupervisionParams(restarts, backoff)
    except ValueError as e:
        raise ConfigError(f"supervision.{e}") from None


def _number(value: object, path: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{path}: must be a number, got {value!r}")
    return float(value)


def _build(item: Mapping[str, Any], path: str) -> FaultSpec:
    action, target = item["action"], item["target"]
    for key, v in (("action", action), ("target", target)):
        if not isinstance(v, str):
            raise ConfigError(f"{path}.{key}: must be a string, got {v!r}")
    t_s = _number(item["t_s"], f"{path}.t_s")
    duration = _number(item.get("duration_s", 0.0), f"{path}.duration_s")
    try:
        return FaultSpec(t_s, action, target, duration)
    except ValueError as e:
        raise ConfigError(f"{path}.{e}") from None
