"""The wire's sender ids and the radio control's value types, apart from the messages.

What a frame's check needs (``swarmnet.transport.validate``, which ``swarm sim`` runs every
loop) without the message classes themselves: their nine frozen dataclasses were ~10-15 ms of
every ``swarm sim``'s start-up, where a simulation builds none of them.
``swarmnet.transport.messages`` re-exports all of these.

Sender ids: UAVs use ``0..MAX_UAV_ID``; the infrastructure processes have reserved ids above
that range (``RADIO_ID``, ``CLOCK_ID``), so a UAV cannot pass for the radio or the clock by
choosing an id.
"""

from __future__ import annotations

MAX_UAV_ID = 9_999
"""Largest UAV id; ids are ``0..MAX_UAV_ID`` (the key segment is ``uav<id>``)."""

RADIO_ID = 10_000
"""Sender id of the radio emulator (the only sender allowed on ``.../<uav>/rx``)."""

CLOCK_ID = 10_001
"""Sender id of the lockstep clock authority (the only sender of ``ClockTick``)."""

SUPERVISOR_ID = 10_002
"""Sender id of the launcher (``swarm run``) when it publishes a ``RunEvent``."""

CONTROL_ID = 10_003
"""Sender id of a radio controller (``swarm radio ctl``) on ``swarm/<run>/radio/ctl``."""

RADIO_ACTIONS = ("partition", "blackout", "heal", "set")
"""``RadioControl.action`` values (the actions of ``swarmnet.radio.schedule``)."""

ControlValue = bool | int | float | str | tuple[float, ...]
"""A ``RadioControl.changes`` value: what a ``[radio]`` key takes."""
