"""An MCAP writer that also streams: every channel and message goes to a ``LiveSink`` too.

``RunRecorder(path, meta, live=sink)`` wraps its ``mcap.writer.Writer`` in a ``TeeWriter``,
so a live view gets exactly the recording's channels (topic, schema name and JSON Schema) and
messages (JSON bytes, log time in Unix ns), in the order they are written. With ``path=None``
the recorder writes to ``NullFile`` and only the sink sees the run.
"""

from __future__ import annotations

from typing import Any, Protocol


class LiveSink(Protocol):
    """Where a live view's messages go (``FoxgloveSink``, a test double)."""

    def channel(self, topic: str, schema_name: str, schema: bytes) -> None:
        """A new channel: JSON messages on ``topic`` with the JSON Schema ``schema``."""

    def log(self, topic: str, data: bytes, log_time_ns: int) -> None:
        """One JSON message on ``topic``."""

    def close(self) -> None:
        """No more messages (the sink may linger so clients get the last ones)."""


class TeeWriter:
    """``mcap.writer.Writer`` with every channel and message also handed to ``sink``."""

    def __init__(self, writer: Any, sink: LiveSink) -> None:
        self._writer = writer
        self._sink = sink
        self._schemas: dict[int, tuple[str, bytes]] = {}
        self._topics: dict[int, str] = {}

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema in the file, remembered for the sink; returns its schema id."""
        schema_id = int(self._writer.register_schema(name=name, encoding=encoding, data=data))
        self._schemas[schema_id] = (name, data)
        return schema_id

    def register_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Any = None
    ) -> int:
        """Register a channel in the file and advertise it to the sink; returns its id."""
        channel_id = int(
            self._writer.register_channel(topic, message_encoding, schema_id, metadata or {})
        )
        name, data = self._schemas[schema_id]
        self._sink.channel(topic, name, data)
        self._topics[channel_id] = topic
        return channel_id

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        """Write one message to the file and hand its bytes to the sink (log time: Unix ns)."""
        self._writer.add_message(channel_id, log_time, data, publish_time, sequence)
        self._sink.log(self._topics[channel_id], data, log_time)

    def __getattr__(self, name: str) -> Any:
        # start, add_metadata, flush, finish: the file's business only.
        return getattr(self._writer, name)


class NullFile:
    """A binary file that keeps nothing: the recorder's target when only a live view wants it."""

    def __init__(self) -> None:
        self._size = 0

    def write(self, data: bytes) -> int:
        """Count ``data`` and drop it; returns its length, as a file would."""
        self._size += len(data)
        return len(data)

    def flush(self) -> None:
        """Nothing to flush: nothing is kept."""

    def close(self) -> None:
        """Nothing to release: the file holds no resource."""

    def tell(self) -> int:
        """Bytes written so far (the MCAP writer asks where it is)."""
        return self._size
