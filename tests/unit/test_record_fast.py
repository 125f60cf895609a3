"""``MessageAdder`` writes the very bytes ``mcap``'s ``add_message`` writes."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from mcap.writer import CompressionType, Writer

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder, fast_add
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"


def _messages(fast: bool) -> bytes:
    out = io.BytesIO()
    w = Writer(out, chunk_size=4096, compression=CompressionType.ZSTD)
    w.start("", "test")
    schema = w.register_schema("s", "jsonschema", b"{}")
    a, b = w.register_channel("/a", "json", schema), w.register_channel("/b", "json", schema)
    adder = fast_add.MessageAdder(w)
    assert adder._fast
    add = adder.add if fast else w.add_message
    for i in range(3000):  # out-of-order times, empty data, chunks closed by size
        add(a if i % 3 else b, 10**9 + (i * 7) % 5, b"x" * (i % 300), i, i % 11)
    w.finish()
    return out.getvalue()


def test_the_fast_path_writes_what_add_message_writes() -> None:
    assert _messages(fast=True) == _messages(fast=False)


def test_a_recorded_run_is_byte_identical_either_way(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from dataclasses import replace

    sc = replace(load_scenario(WORLDS / "split_merge.toml"), duration_s=3.0)
    files = []
    for fast in (True, False):
        if not fast:
            monkeypatch.setattr(fast_add, "Writer", type(None))  # not recognised: add_message
        path = tmp_path / f"{fast}.mcap"
        with RunRecorder(path, sc.meta()) as rec:
            simulate(sc, recorder=rec)
        files.append(path.read_bytes())
    assert files[0] == files[1]


def test_the_neighbours_message_is_what_json_dumps_writes() -> None:
    import json

    from swarmnet.record.writer import _neighbours_json

    neighbours = {5: (1, 2), 1: (), 2: (5, 1, 7)}
    for heard in (None, {5: (1,), 2: (7, 5)}):
        entries = []
        for uav in sorted(neighbours):
            entry = {"id": uav, "ids": list(neighbours[uav]), "count": len(neighbours[uav])}
            if heard is not None:
                entry["heard"] = list(heard.get(uav, ()))
            entries.append(entry)
        for t in (0.1, 3, 46.300000000000004):
            want = json.dumps({"loop": 7, "t": t, "neighbours": entries}, separators=(",", ":"))
            assert _neighbours_json(7, t, neighbours, heard) == want.encode()
