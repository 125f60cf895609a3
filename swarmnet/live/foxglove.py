"""The live Foxglove view: the recording's channels served over the Foxglove WebSocket protocol.

``FoxgloveSink(host, port)`` starts a ``foxglove-sdk`` WebSocket server (subprotocol
``foxglove.sdk.v1``) on that address only, with a context of its own, and is a ``LiveSink``:
``RunRecorder(..., live=sink)`` advertises every recording channel as a JSON channel with the
same topic, schema name and JSON Schema, and logs every message with its log time. Foxglove
(desktop or web: *Open connection* -> *Foxglove WebSocket* -> ``ws://HOST:PORT``) shows it like
``run.mcap``.

A client gets only what is logged after it subscribes, so the messages written once at the
start (``/swarm/scene``: trees and goal; ``/swarm/scenario``) are *latched*: when a client
subscribes to one of them, the newest one is logged again with the next message of the run
(with that message's log time: a live player may drop what is older than what it shows).

``foxglove-sdk`` is an optional extra (``pip install 'swarmnet[foxglove]'``): it is imported
here only, and ``FoxgloveMissing`` (a ``ConfigError``: exit code 2) says how to install it.
The SDK runs one Tokio worker per CPU by default; ``TOKIO_WORKER_THREADS=1`` is set (unless
the environment sets it) so the live view takes one thread on a small machine.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any, Final

from swarmnet.errors import ConfigError

DEFAULT_HOST: Final = "127.0.0.1"
DEFAULT_PORT: Final = 8765
DEFAULT_ADDRESS: Final = f"{DEFAULT_HOST}:{DEFAULT_PORT}"
LATCHED: Final = ("/swarm/scene", "/swarm/scenario")
"""Topics written once at the start; logged again for every client that subscribes."""
LINGER_S: Final = 0.3
"""``close`` waits this long before stopping the server, so clients get the last messages."""


class FoxgloveMissing(ConfigError):
    """``--foxglove`` was given but foxglove-sdk is not installed."""


def parse_address(text: str, option: str = "--foxglove") -> tuple[str, int]:
    """``HOST:PORT`` (or ``PORT``: on 127.0.0.1) -> (host, port); port 0 picks a free one."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host, port_text = DEFAULT_HOST, text
    host = host.strip("[]") or DEFAULT_HOST
    try:
        port = int(port_text)
    except ValueError:
        raise ConfigError(f"{option}: expected HOST:PORT, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise ConfigError(f"{option}: port must be 0..65535, got {port}")
    return host, port


def require_foxglove() -> None:
    """``FoxgloveMissing`` unless foxglove-sdk can be imported (it imports in ~0.03 s)."""
    _import_foxglove()


def reserve_address(text: str) -> tuple[str, int]:
    """``parse_address`` for a server another process will start: port 0 becomes a port free
    now, and a port already taken is a ``ConfigError`` here rather than a failure there."""
    import socket

    host, port = parse_address(text)
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        try:
            probe.bind((host, port))
        except OSError as e:
            raise ConfigError(f"--foxglove {text}: cannot listen there ({e.strerror})") from None
        return host, int(probe.getsockname()[1])


def _import_foxglove() -> Any:
    os.environ.setdefault("TOKIO_WORKER_THREADS", "1")
    try:
        import foxglove
    except ImportError:
        raise FoxgloveMissing(
            "--foxglove: the live view needs foxglove-sdk, which is not installed: "
            "pip install 'swarmnet[foxglove]' (in a clone: pip install -e '.[foxglove]')"
        ) from None
    return foxglove


class FoxgloveSink:
    """A Foxglove WebSocket server streaming the recording's channels (a ``LiveSink``)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT) -> None:
        foxglove = _import_foxglove()
        self._fox = foxglove
        self._context = foxglove.Context()
        self._channels: dict[str, Any] = {}
        self._latest: dict[str, tuple[bytes, int]] = {}
        self._relog: set[str] = set()
        self._lock = threading.Lock()

        def on_subscribe(_listener: Any, _client: Any, channel: Any) -> None:
            # On the server's thread: only note it; the next log() sends it.
            if channel.topic in LATCHED:
                with self._lock:
                    self._relog.add(channel.topic)

        listener = type("_Listener", (foxglove.ServerListener,), {"on_subscribe": on_subscribe})
        try:
            self._server = foxglove.start_server(
                name="swarmnet",
                host=host,
                port=port,
                context=self._context,
                server_listener=listener(),
            )
        except Exception as e:  # the SDK raises its own error type for a taken port
            raise ConfigError(f"--foxglove {host}:{port}: cannot listen there ({e})") from None
        self.host = host
        self.port = int(self._server.port)
        self._closed = False

    @property
    def url(self) -> str:
        """The address a Foxglove client opens: ``ws://HOST:PORT`` (the port actually bound)."""
        return f"ws://{self.host}:{self.port}"

    def channel(self, topic: str, schema_name: str, schema: bytes) -> None:
        """Advertise JSON ``topic`` with JSON Schema ``schema`` (a known topic is left alone)."""
        if topic in self._channels:
            return
        fox = self._fox
        self._channels[topic] = fox.Channel(
            topic,
            message_encoding="json",
            schema=fox.Schema(name=schema_name, encoding="jsonschema", data=schema),
            context=self._context,
        )

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """Send one message on ``topic`` stamped ``log_time_ns`` (Unix ns); latched topics are kept
        to send again to a client that joins later."""
        if self._closed:
            return
        if topic in LATCHED:
            self._latest[topic] = (data, log_time_ns)
        if self._relog:
            with self._lock:
                again, self._relog = self._relog, set()
            for latched in sorted(again):
                if latched in self._latest and latched != topic:
                    # Stamped now: a live player may drop a message older than what it shows.
                    self._channels[latched].log(self._latest[latched][0], log_time=log_time_ns)
        self._channels[topic].log(data, log_time=log_time_ns)

    def close(self) -> None:
        """Stop the server (after ``LINGER_S``); idempotent."""
        if self._closed:
            return
        self._closed = True
        time.sleep(LINGER_S)
        self._server.stop()
        for channel in self._channels.values():
            channel.close()
