"""Live fault requests (``swarm fault``): what travels on ``swarm/<run>/fault/ctl``.

A request is a ``RunEvent`` of kind ``fault_request`` whose detail is
``"<action> <target> <duration_s>"``: the codec already checks that shape (bounded text, the
supervisor's sender id), so no new wire kind is needed. The launcher applies it at once, as it
applies a scheduled ``[[faults]]`` entry, and answers with a ``RunEvent`` of kind ``fault`` on
``swarm/<run>/events`` whose detail contains ``(live <seq>)``.
"""

from __future__ import annotations

from swarmnet.faults import FaultSpec
from swarmnet.transport import security
from swarmnet.transport.messages import RunEvent

REQUEST_KIND = "fault_request"


def fault_ctl_key(run: str) -> str:
    """``swarm/<run>/fault/ctl`` (its access rule lives with the others in ``security``)."""
    return security.fault_ctl(run)


def encode_request(seq: int, spec: FaultSpec) -> RunEvent:
    """``spec`` as a ``fault_request`` event numbered ``seq`` (its ``t_s`` is not sent: the launcher
    applies it at once)."""
    detail = f"{spec.action} {spec.target} {spec.duration_s!r}"
    return RunEvent(seq, 0.0, REQUEST_KIND, None, detail)


def decode_request(event: RunEvent) -> FaultSpec:
    """The ``FaultSpec`` of a request; ``ValueError`` naming the problem if it is not one."""
    if event.kind != REQUEST_KIND:
        raise ValueError(f"kind: expected {REQUEST_KIND!r}, got {event.kind!r}")
    parts = event.detail.split()
    if len(parts) != 3:
        raise ValueError(f"expected 'ACTION TARGET DURATION', got {event.detail!r}")
    action, target, duration = parts
    try:
        seconds = float(duration)
    except ValueError:
        raise ValueError(f"duration: expected a number, got {duration!r}") from None
    return FaultSpec(0.0, action, target, seconds)


def source_tag(seq: int) -> str:
    """The source of a live fault's record and events: the answer's marker."""
    return f"live {seq}"
