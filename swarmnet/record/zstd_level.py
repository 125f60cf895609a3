"""The zstd level of a recording's chunks: 1, with one compressor kept per thread.

The mcap library compresses each chunk with ``zstandard.compress(data)``: level 3 and a new
compressor (its context allocated again) every chunk. Measured on this project's recordings
(``benchmarks/bench_record.py``, one core, CPU ms a loop; docs/benchmarks.md):

| UAVs | ``zstandard.compress`` | level 3, kept | level 1, kept | file, level 1 / level 3 |
|---:|---:|---:|---:|---:|
| 9 | 0.017 | 0.014 | 0.010 | 0.99 |
| 100 | 0.25 | 0.24 | 0.14 | 1.01 |
| 1000 | 5.5 | 4.4 | 3.0 | 1.18 |

so level 1 halves the compression at every size for a file as large or at most 18 % larger.
``use_level`` gives the library a stand-in for its ``zstandard`` module whose ``compress``
does that; the chunks are ordinary zstd frames (any MCAP reader reads them), and the level
is the file's only difference (``tests/unit/test_record_zstd.py``).
"""

from __future__ import annotations

import threading
from typing import Any

import mcap.writer
import zstandard

LEVEL = 1
"""The chunks' zstd level."""


class _Zstandard:
    """``zstandard`` as mcap's writer uses it (``compress``), at ``LEVEL``, one compressor
    per thread (a compressor is not safe to share between threads)."""

    def __init__(self, level: int) -> None:
        self.level = level
        self._local = threading.local()

    def compress(self, data: bytes) -> bytes:
        compressor = getattr(self._local, "compressor", None)
        if compressor is None:
            compressor = self._local.compressor = zstandard.ZstdCompressor(level=self.level)
        return bytes(compressor.compress(data))

    def __getattr__(self, name: str) -> Any:
        return getattr(zstandard, name)


_STAND_IN = _Zstandard(LEVEL)


def use_level() -> None:
    """Make mcap's writer compress chunks at ``LEVEL`` (idempotent; every writer of the
    process: all of them are recordings)."""
    writer_module: Any = mcap.writer
    if getattr(writer_module, "zstandard", None) is not _STAND_IN:
        writer_module.zstandard = _STAND_IN
