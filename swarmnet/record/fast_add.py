"""A cheaper ``mcap.writer.Writer.add_message`` for the per-loop messages of a recording.

The mcap library's ``add_message`` builds a ``Message`` dataclass and writes its six fields
one ``struct.pack`` at a time, about 8-30 us a message; a 9-UAV loop writes 12 of them and
a 1000-UAV loop 1003. ``MessageAdder`` appends the same Message record (opcode, length,
channel, sequence, log time, publish time, data) with one pack to the open chunk and keeps
the chunk's message index and the file's statistics exactly as ``add_message`` does, so the
file is byte for byte the one the library writes (``tests/unit/test_record_fast.py``).
``add_many`` writes a whole loop's messages (one log time) with one buffer write; the chunk's
size cap is checked after them, so a loop is never split over two chunks by the cap.

It reaches into the writer's private state (mcap 1.x, chunked, not a live tee); where that
state is not as expected it falls back to ``add_message`` itself.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from itertools import accumulate, chain, repeat
from typing import Any

from mcap.records import MessageIndex
from mcap.writer import Writer

_MESSAGE_OPCODE = 0x05
_HEAD = struct.Struct("<BQHIQQ")
"""opcode, record length, channel id, sequence, log time, publish time."""
_HEAD_FIELDS = 2 + 4 + 8 + 8
_OPEN = struct.Struct("<BQ")
_TAIL = struct.Struct("<HIQQ")
_HEAD_SIZE = _HEAD.size
_INDEX_OPCODE = 0x07


class _PackedIndex(MessageIndex):
    """A chunk's message index for one channel, written with one pack (the library writes
    two packs per entry: ~0.2 s for 30 loops of 1000 UAVs). Same bytes."""

    def write(self, stream: Any) -> None:
        size = 16 * len(self.records)
        flat = chain.from_iterable(self.records)
        n = 2 * len(self.records)
        stream.write(
            struct.pack(f"<BQHI{n}Q", _INDEX_OPCODE, 6 + size, self.channel_id, size, *flat)
        )


class MessageAdder:
    """``add(channel, log_time, data, publish_time, sequence)`` with ``add_message``'s effect."""

    def __init__(self, writer: Any) -> None:
        self._writer = writer
        self._fast = False
        if type(writer) is Writer:
            chunk = getattr(writer, "_Writer__chunk_builder", None)
            stats = getattr(writer, "_Writer__statistics", None)
            record = getattr(chunk, "record_writer", None)
            if (
                chunk is not None
                and stats is not None
                and hasattr(record, "_buffer")
                and hasattr(chunk, "message_indices")
                and hasattr(writer, "_Writer__maybe_finalize_chunk")
            ):
                self._chunk, self._stats, self._fast = chunk, stats, True

    def add(
        self, channel: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        """Append one message to the open chunk (or hand it to ``add_message``)."""
        self.add_many((channel,), log_time, (data,), publish_time, sequence)

    def add_many(
        self,
        channels: Sequence[int],
        log_time: int,
        data: Sequence[bytes],
        publish_time: int,
        sequence: int = 0,
    ) -> None:
        """Append one message per ``(channels[k], data[k])``, all at ``log_time``, in order."""
        if not self._fast:
            for channel, payload in zip(channels, data, strict=True):
                self._writer.add_message(channel, log_time, payload, publish_time, sequence)
            return
        if not data:
            return
        chunk = self._note(log_time, len(data))
        counts = self._stats.channel_message_counts
        buffer = chunk.record_writer._buffer
        indices = chunk.message_indices
        offset = buffer.tell()
        pack = _HEAD.pack
        publish = publish_time
        parts: list[bytes] = []
        for channel, payload in zip(channels, data, strict=True):
            counts[channel] += 1
            index = indices.get(channel)
            if not index:
                index = indices[channel] = _PackedIndex(channel_id=channel, records=[])
            index.records.append((log_time, offset))
            size = len(payload)
            head = pack(_MESSAGE_OPCODE, _HEAD_FIELDS + size, channel, sequence, log_time, publish)
            parts += (head, payload)
            offset += _HEAD_SIZE + size
        buffer.write(b"".join(parts))
        self._writer._Writer__maybe_finalize_chunk()

    def _note(self, log_time: int, n: int) -> Any:
        """Count ``n`` messages at ``log_time`` in the file's statistics and the open chunk's
        times; returns the open chunk."""
        stats, chunk = self._stats, self._chunk
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.message_count += n
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        chunk.num_messages += n
        return chunk

    def add_same(
        self, channel: int, log_time: int, data: Sequence[bytes], publish_time: int
    ) -> None:
        """``add_many`` of messages all on one ``channel`` (sequence 0): a time's events. The
        index entries and statistics in one step each, not one per message."""
        if not self._fast:
            self.add_many([channel] * len(data), log_time, data, publish_time)
            return
        if not data:
            return
        n = len(data)
        chunk = self._note(log_time, n)
        self._stats.channel_message_counts[channel] += n
        buffer = chunk.record_writer._buffer
        index = chunk.message_indices.get(channel)
        if not index:
            index = chunk.message_indices[channel] = _PackedIndex(channel_id=channel, records=[])
        sizes = list(map(len, data))
        # Every head is the same but for the record length: opcode, length, then this tail.
        tail = _TAIL.pack(channel, 0, log_time, publish_time)
        heads = [_OPEN.pack(_MESSAGE_OPCODE, _HEAD_FIELDS + size) + tail for size in sizes]
        start = buffer.tell()
        offsets = accumulate((_HEAD_SIZE + size for size in sizes[:-1]), initial=start)
        index.records.extend(zip(repeat(log_time), offsets))
        buffer.write(b"".join(chain.from_iterable(zip(heads, data, strict=True))))
        self._writer._Writer__maybe_finalize_chunk()
