"""Counting rejected payloads: receivers decode through a ``RejectCounter`` and keep flying."""

from __future__ import annotations

import threading
from typing import overload

from swarmnet.errors import CodecError
from swarmnet.transport.codec import M, check_receiver, check_sender, decode, decode_rx_rows
from swarmnet.transport.messages import Message
from swarmnet.transport.rx_rows import RxRows
from swarmnet.transport.validate import MALFORMED, Rejected


class RejectCounter:
    """Counts rejected payloads by reason; thread-safe (Zenoh callbacks run on its threads).

    Receivers decode through ``decode`` here so a bad message is counted and dropped, never
    raised into their loop::

        odom_batch = rejects.decode(key, payload, RxBatch)
        if odom_batch is None:
            return          # counted; rejects.last says why
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self.last: str | None = None
        """The latest rejection as ``"<key>: <reason>: <detail>"``, for the event log."""

    def record(self, error: CodecError, key: str = "") -> None:
        """Count ``error`` by its reason; ``last`` names it with ``key``."""
        reason = error.reason if isinstance(error, Rejected) else MALFORMED
        with self._lock:
            self._counts[reason] = self._counts.get(reason, 0) + 1
            self.last = f"{key}: {error}" if key else str(error)

    @overload
    def decode(self, key: str, payload: bytes, expected_kind: type[M]) -> M | None: ...
    @overload
    def decode(self, key: str, payload: bytes, expected_kind: None = None) -> Message | None: ...
    def decode(
        self, key: str, payload: bytes, expected_kind: type[M] | None = None
    ) -> Message | None:
        """``decode`` plus ``check_sender``; ``None`` (and counted) if either rejects."""
        try:
            msg = decode(payload, expected_kind)
            check_sender(key, msg)
        except CodecError as e:
            self.record(e, key)
            return None
        return msg

    def decode_rx_rows(self, key: str, payload: bytes) -> RxRows | None:
        """``decode(key, payload, RxBatch)`` with the entries as columns (``RxRows``)."""
        try:
            rx = decode_rx_rows(payload)
            check_receiver(key, rx)
        except CodecError as e:
            self.record(e, key)
            return None
        return rx

    @property
    def total(self) -> int:
        """Rejected payloads of every reason."""
        with self._lock:
            return sum(self._counts.values())

    def snapshot(self) -> dict[str, int]:
        """A copy of the counts by reason (reasons never seen are absent)."""
        with self._lock:
            return dict(self._counts)
