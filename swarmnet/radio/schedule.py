"""Scheduled radio events: partitions, blackouts, heals and parameter changes at set times.

A scenario's ``[[radio_schedule]]`` tables make a run with radio faults reproducible::

    [[radio_schedule]]
    t_s = 20.0
    action = "partition"          # partition | blackout | heal | set
    groups = [[0, 1, 2], [3, 4, 5]]

    [[radio_schedule]]
    t_s = 25.0
    action = "blackout"
    uav = 4

    [[radio_schedule]]
    t_s = 30.0
    action = "set"
    changes = { "loss.iid_p" = 0.3, "delay.base_s" = 0.2 }

    [[radio_schedule]]
    t_s = 40.0
    action = "heal"

Every runner applies the events the same way, through ``RadioRelay``: an event with time
``t_s`` takes effect before the first frame stamped ``>= t_s`` is decided (``swarm sim`` and
lockstep: before the relay's tick of the first loop with ``t >= t_s``; realtime: by the frame's
simulated stamp), and ``swarmnet.evaluation.reach_graphs`` replays the schedule so the radio-reach
graph of every loop reflects the channel's state at that loop. Events with equal ``t_s`` apply
in file order.

``apply_event`` is the one place that maps an event onto ``RadioChannel``; the live control
message (``swarm radio ctl``) goes through it too.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from swarmnet.errors import ConfigError
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import RadioParams

ACTIONS = ("partition", "blackout", "heal", "set")

SLACK_S = 1e-9
"""An event at ``t_s`` is due at any time ``>= t_s - SLACK_S``: loop times are ``k * dt`` in
floating point, and ``200 * 0.1`` must count as 20 s."""

ChangeValue = bool | int | float | str | tuple[float, ...]
"""What a ``set`` change may carry: the scalar types of ``RadioParams`` fields, or numbers."""


@dataclass(frozen=True)
class RadioEvent:
    """One change of the radio channel at simulated time ``t_s``.

    ``groups`` is used by ``partition`` (UAVs in no group form one more group), ``uav`` by
    ``blackout`` and ``changes`` (dotted ``[radio]`` keys, sorted) by ``set``.
    """

    t_s: float
    action: str
    groups: tuple[tuple[int, ...], ...] = ()
    uav: int | None = None
    changes: tuple[tuple[str, ChangeValue], ...] = ()

    def __post_init__(self) -> None:
        if not 0.0 <= self.t_s < math.inf:
            raise ValueError(f"t_s: must be >= 0, got {self.t_s}")
        if self.action not in ACTIONS:
            raise ValueError(f"action: must be one of {', '.join(ACTIONS)}, got {self.action!r}")
        if self.action == "partition":
            if not self.groups or any(not g for g in self.groups):
                raise ValueError(f"groups: must be non-empty arrays of UAV ids, got {self.groups}")
            seen: set[int] = set()
            for g in self.groups:
                for uav in g:
                    if uav in seen:
                        raise ValueError(f"groups: UAV {uav} is in more than one group")
                    seen.add(uav)
        if self.action == "blackout" and self.uav is None:
            raise ValueError("uav: blackout needs the UAV id")
        if self.action == "set" and not self.changes:
            raise ValueError("changes: set needs at least one KEY = VALUE")

    def describe(self) -> str:
        """One line for event logs: ``partition [0,1,2] [3,4,5]``, ``set loss.iid_p=0.3``."""
        if self.action == "partition":
            return "partition " + " ".join("[" + ",".join(map(str, g)) + "]" for g in self.groups)
        if self.action == "blackout":
            return f"blackout UAV {self.uav}"
        if self.action == "set":
            return "set " + " ".join(f"{k}={v}" for k, v in self.changes)
        return "heal"


def apply_event(channel: RadioChannel, event: RadioEvent) -> None:
    """Apply ``event`` to ``channel``; ``ValueError`` (nothing changed) if the channel refuses."""
    if event.action == "partition":
        channel.partition(event.groups)
    elif event.action == "blackout":
        assert event.uav is not None
        channel.blackout(event.uav)
    elif event.action == "heal":
        channel.heal()
    else:
        channel.update(dict(event.changes))


class ScheduleCursor:
    """Hands out the events of a time-sorted schedule once each, as time passes."""

    def __init__(self, events: Sequence[RadioEvent]) -> None:
        self._events = sorted(events, key=lambda e: e.t_s)  # stable: file order on ties
        self._next = 0

    def due(self, t: float) -> list[RadioEvent]:
        """The events not handed out yet with ``t_s <= t`` (within ``SLACK_S``), in order."""
        start = self._next
        events = self._events
        while self._next < len(events) and events[self._next].t_s <= t + SLACK_S:
            self._next += 1
        return events[start : self._next]

    @property
    def pending(self) -> bool:
        """True while events are left to hand out."""
        return self._next < len(self._events)


# --- parsing ---------------------------------------------------------------------------------


def _ids(value: object, path: str, known: set[int] | None) -> tuple[int, ...]:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{path}: must be a non-empty array of UAV ids, got {value!r}")
    out = []
    for i, uav in enumerate(value):
        if isinstance(uav, bool) or not isinstance(uav, int):
            raise ConfigError(f"{path}[{i}]: must be a UAV id (integer), got {uav!r}")
        if known is not None and uav not in known:
            raise ConfigError(f"{path}[{i}]: no UAV {uav} in the scenario (ids 0..{max(known)})")
        out.append(uav)
    return tuple(out)


def _change(value: object, path: str) -> ChangeValue:
    if isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list) and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        return tuple(float(v) for v in value)
    raise ConfigError(
        f"{path}: must be a number, boolean, string or array of numbers, got {value!r}"
    )


def _flatten(table: Mapping[str, object], prefix: str, path: str) -> dict[str, ChangeValue]:
    """``{"loss": {"iid_p": 0.3}}`` and ``{"loss.iid_p": 0.3}`` both to ``{"loss.iid_p": 0.3}``."""
    out: dict[str, ChangeValue] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, name + ".", path))
        else:
            out[name] = _change(value, f"{path}.{name}")
    return out


def parse_event(item: object, path: str, uav_ids: Sequence[int] | None = None) -> RadioEvent:
    """One ``[[radio_schedule]]`` table to a ``RadioEvent``; errors name ``path``."""
    if not isinstance(item, Mapping):
        raise ConfigError(f"{path}: must be a table, got {item!r}")
    allowed = {"t_s", "action", "groups", "uav", "changes"}
    unknown = sorted(set(item) - allowed)
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown key (known: {', '.join(sorted(allowed))})")
    t = item.get("t_s")
    if isinstance(t, bool) or not isinstance(t, int | float):
        raise ConfigError(f"{path}.t_s: must be a number, got {t!r}")
    if not 0.0 <= t < math.inf:
        raise ConfigError(f"{path}.t_s: must be >= 0, got {t}")
    action = item.get("action")
    if action not in ACTIONS:
        raise ConfigError(f"{path}.action: must be one of {', '.join(ACTIONS)}, got {action!r}")
    known = set(uav_ids) if uav_ids is not None else None
    expected = {"partition": "groups", "blackout": "uav", "set": "changes", "heal": None}[action]
    for key in ("groups", "uav", "changes"):
        if key in item and key != expected:
            raise ConfigError(f"{path}.{key}: not used by action {action!r}")
        if key == expected and key not in item:
            raise ConfigError(f"{path}.{key}: missing; action {action!r} needs it")
    groups: tuple[tuple[int, ...], ...] = ()
    uav: int | None = None
    changes: tuple[tuple[str, ChangeValue], ...] = ()
    if action == "partition":
        raw = item["groups"]
        if not isinstance(raw, list) or not raw:
            raise ConfigError(f"{path}.groups: must be an array of arrays of UAV ids, got {raw!r}")
        groups = tuple(_ids(g, f"{path}.groups[{i}]", known) for i, g in enumerate(raw))
    elif action == "blackout":
        raw_uav = item["uav"]
        uav = _ids([raw_uav], f"{path}.uav", known)[0] if isinstance(raw_uav, int) else None
        if uav is None or isinstance(raw_uav, bool):
            raise ConfigError(f"{path}.uav: must be a UAV id (integer), got {raw_uav!r}")
    elif action == "set":
        raw = item["changes"]
        if not isinstance(raw, Mapping) or not raw:
            raise ConfigError(f"{path}.changes: must be a non-empty table, got {raw!r}")
        changes = tuple(sorted(_flatten(raw, "", f"{path}.changes").items()))
    try:
        return RadioEvent(float(t), str(action), groups, uav, changes)
    except ValueError as exc:
        raise ConfigError(f"{path}.{exc}") from None


def parse_schedule(
    value: object, radio: RadioParams, uav_ids: Sequence[int] | None = None
) -> tuple[RadioEvent, ...]:
    """The ``radio_schedule`` array of a scenario, validated, in time order.

    ``set`` changes are checked by applying them, in time order, to ``radio`` (the scenario's
    ``[radio]`` parameters), so a change that is only invalid after an earlier one (a
    ``ramp_start_m`` beyond a lowered ``range_m``) is caught at load time, not mid-run.
    """
    if not isinstance(value, list):
        raise ConfigError(f"radio_schedule: must be an array of tables, got {value!r}")
    parsed = [parse_event(item, f"radio_schedule[{i}]", uav_ids) for i, item in enumerate(value)]
    order = sorted(range(len(parsed)), key=lambda i: parsed[i].t_s)
    params = radio
    for i in order:
        event = parsed[i]
        if event.action == "set":
            try:
                params = params.with_changes(dict(event.changes))
            except ValueError as exc:
                raise ConfigError(f"radio_schedule[{i}].changes.{exc}") from None
    return tuple(parsed[i] for i in order)
