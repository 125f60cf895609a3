"""A recording's chunks are zstd at ``zstd_level.LEVEL``, readable as before."""

from __future__ import annotations

import threading
from pathlib import Path

import zstandard
from mcap.records import Chunk
from mcap.stream_reader import StreamReader

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder, read_run, zstd_level
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"


def _chunks(path: Path) -> list[Chunk]:
    with path.open("rb") as f:
        return [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]


def test_chunks_are_compressed_at_the_chosen_level(tmp_path: Path) -> None:
    scenario = load_scenario(WORLDS / "boids_3d_4.toml", duration_s=4.0)
    path = tmp_path / "run.mcap"
    with RunRecorder(path, scenario.meta()) as rec:
        result = simulate(scenario, recorder=rec)
    chunks = _chunks(path)
    assert len(chunks) >= 4 and {c.compression for c in chunks} == {"zstd"}
    at_level = zstandard.ZstdCompressor(level=zstd_level.LEVEL)
    default = zstandard.ZstdCompressor()  # the library's own: level 3
    for c in chunks:
        data = zstandard.ZstdDecompressor().decompress(c.data)
        assert len(data) == c.uncompressed_size
        assert c.data == at_level.compress(data)
    assert any(c.data != default.compress(zstandard.decompress(c.data)) for c in chunks)
    run = read_run(path)
    assert run.positions.shape == result.positions.shape
    assert (run.positions == result.positions).all()


def test_each_thread_compresses_with_its_own_compressor() -> None:
    stand_in = zstd_level._Zstandard(zstd_level.LEVEL)
    data = [bytes([i]) * 50_000 + bytes(range(256)) * 40 for i in range(8)]
    out: dict[int, list[bytes]] = {}

    def work(k: int) -> None:
        out[k] = [stand_in.compress(d) for d in data for _ in range(5)]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    want = [zstandard.ZstdCompressor(level=zstd_level.LEVEL).compress(d) for d in data]
    for k in range(4):
        assert out[k] == [w for w in want for _ in range(5)]
