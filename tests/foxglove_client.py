"""A Foxglove WebSocket client for the tests: the protocol as the Foxglove app speaks it.

Connects with the subprotocol ``foxglove.sdk.v1``, reads ``serverInfo`` and every
``advertise``, subscribes to every channel as soon as it is advertised, and collects the
binary message frames (``0x01 | u32 LE subscription id | u64 LE log time ns | payload``),
each decoded as JSON and validated against the JSON Schema its channel advertised (and, for
``foxglove.*`` schemas, built as Foxglove's own message: ``foxglove_check``).
"""

from __future__ import annotations

import json
import struct
import time
from dataclasses import dataclass, field
from typing import Any

import jsonschema
from foxglove_check import to_foxglove
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01


@dataclass
class Received:
    topic: str
    log_time: int
    arrived: float
    """``time.monotonic()`` at arrival."""
    data: bytes
    message: Any


@dataclass
class Session:
    server_info: dict[str, Any] | None = None
    channels: dict[int, dict[str, Any]] = field(default_factory=dict)
    """Advertised channels by id (id, topic, encoding, schemaName, schema, ...)."""
    messages: list[Received] = field(default_factory=list)
    closed: bool = False
    statuses: list[dict[str, Any]] = field(default_factory=list)
    """The server's ``status`` messages (a refused subscription says why), for failure reports."""
    advertised_at: dict[str, float] = field(default_factory=dict)
    """``time.monotonic()`` when each topic was first advertised."""

    def topics(self) -> set[str]:
        return {c["topic"] for c in self.channels.values()}

    def on(self, topic: str) -> list[Received]:
        return [m for m in self.messages if m.topic == topic]


def _connect(url: str, timeout_s: float) -> Any:
    """Connect, retrying while nobody listens yet (``swarm run`` prints the address before
    its recorder process has started the server)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=timeout_s)  # type: ignore[list-item]
        except ConnectionRefusedError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def listen(url: str, duration_s: float, *, connect_timeout_s: float = 30.0) -> Session:
    """Subscribe to everything at ``url`` for up to ``duration_s`` (or until the server goes)."""
    session = Session()
    validators: dict[int, Any] = {}
    sub_channel: dict[int, int] = {}
    deadline = time.monotonic() + duration_s
    with _connect(url, connect_timeout_s) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        while (left := deadline - time.monotonic()) > 0:
            try:
                frame = ws.recv(timeout=min(left, 0.5))
            except TimeoutError:
                continue
            except ConnectionClosed:
                session.closed = True
                break
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    session.server_info = op
                elif op["op"] == "advertise":
                    subs = []
                    for ch in op["channels"]:
                        session.channels[ch["id"]] = ch
                        session.advertised_at.setdefault(ch["topic"], time.monotonic())
                        assert ch["encoding"] == "json", ch
                        validators[ch["id"]] = jsonschema.Draft7Validator(json.loads(ch["schema"]))
                        sub_id = len(sub_channel) + 1
                        sub_channel[sub_id] = ch["id"]
                        subs.append({"id": sub_id, "channelId": ch["id"]})
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                elif op["op"] == "status":
                    session.statuses.append(op)
                continue
            assert frame[0] == MESSAGE_DATA, frame[:1]
            sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
            payload = frame[13:]
            channel = session.channels[sub_channel[sub_id]]
            message = json.loads(payload)
            validators[channel["id"]].validate(message)
            if channel["schemaName"].startswith("foxglove."):
                to_foxglove(channel["schemaName"], message)
            session.messages.append(
                Received(channel["topic"], log_time, time.monotonic(), payload, message)
            )
    return session
