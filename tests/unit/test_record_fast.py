"""``MessageAdder`` writes the very bytes ``mcap``'s ``add_message`` writes."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import pytest
from mcap.writer import CompressionType, Writer

from swarmnet.config import load_scenario
from swarmnet.record import SIM_EPOCH_NS, RunRecorder, UavSample, fast_add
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


def test_messages_of_one_channel_at_once_are_what_add_message_writes() -> None:
    """``add_same`` (a time's events): batches of 0-40 messages, out-of-order times, empty
    data, chunks closed by flushes between batches, the same bytes as one ``add_message``
    each; with chunks closed by size (after a batch, never inside one), as ``add_many``."""
    files: dict[str, bytes] = {}
    for mode, chunk_size in (("same", 1 << 30), ("library", 1 << 30), ("same", 4096),
                             ("many", 4096)):  # fmt: skip
        out = io.BytesIO()
        w = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        w.start("", "test")
        schema = w.register_schema("s", "jsonschema", b"{}")
        a, b = w.register_channel("/a", "json", schema), w.register_channel("/b", "json", schema)
        adder = fast_add.MessageAdder(w)
        for i in range(300):
            channel, time = (a if i % 3 else b), 10**9 + (i * 7) % 5
            batch = [bytes([65 + i % 26]) * ((i * j) % 200) for j in range(i % 41)]
            if mode == "same":
                adder.add_same(channel, time, batch, i)
            elif mode == "many":
                adder.add_many([channel] * len(batch), time, batch, i)
            else:
                for data in batch:
                    w.add_message(channel, time, data, i)
            if i % 7 == 6:
                w.flush()
        w.finish()
        files[f"{mode} {chunk_size}"] = out.getvalue()
    assert files[f"same {1 << 30}"] == files[f"library {1 << 30}"]
    assert files["same 4096"] == files["many 4096"]
    assert files["same 4096"] != files[f"same {1 << 30}"], "some chunk closed by size"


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


def _neighbour_entries(neighbours: Any, heard: Any) -> list[dict[str, Any]]:
    """The ``/swarm/neighbours`` entries of a loop as the dicts they stand for."""
    entries = []
    for uav in sorted(neighbours):
        entry = {"id": uav, "ids": list(neighbours[uav]), "count": len(neighbours[uav])}
        if heard is not None:
            entry["heard"] = list(heard.get(uav, ()))
        entries.append(entry)
    return entries


def test_the_neighbours_message_is_what_json_dumps_writes() -> None:
    import json

    from swarmnet.record.link_keys import IdLists
    from swarmnet.record.loop_text import neighbours_json

    neighbours = {5: (1, 2), 1: (), 2: (5, 1, 7)}
    for heard in (None, {5: (1,), 2: (7, 5)}):
        entries = _neighbour_entries(neighbours, heard)
        for t in (0.1, 3, 46.300000000000004):
            want = json.dumps({"loop": 7, "t": t, "neighbours": entries}, separators=(",", ":"))
            got = neighbours_json(
                7,
                t,
                IdLists.from_mapping(neighbours),
                None if heard is None else IdLists.from_mapping(heard),
            )
            assert got == want.encode()


def _reference_messages(
    ns: int, loop: int, t: float, samples: list[UavSample], neighbours: Any, heard: Any, graph: Any
) -> list[bytes]:
    """A loop's messages as the dicts they stand for, through json.dumps (what a reader sees),
    the radio graph through ``RadioGraph`` (the definition)."""
    import json
    import math

    def vec(v: Any) -> dict[str, float]:
        return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}

    def dumps(obj: Any) -> bytes:
        return json.dumps(obj, separators=(",", ":")).encode()

    states = {"loop": loop, "t": t, "uavs": [
        {"id": s.uav_id, "position": vec(s.position), "velocity": vec(s.velocity),
         "odom_position": vec(s.odom_position)} for s in samples]}  # fmt: skip
    entries = _neighbour_entries(neighbours, heard)
    known = {s.uav_id: s.position for s in samples}
    out = [dumps(states), dumps({"loop": loop, "t": t, "neighbours": entries})]
    out.append(graph.loop(ns, known, neighbours, heard))
    sec, nsec = divmod(ns, 1_000_000_000)
    for s in samples:
        vx, vy = s.velocity[0], s.velocity[1]
        q = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        if vx * vx + vy * vy >= 1e-12:
            half = 0.5 * math.atan2(vy, vx)
            q["z"], q["w"] = math.sin(half), math.cos(half)
        pose = {"timestamp": {"sec": sec, "nsec": nsec}, "frame_id": "world",
                "pose": {"position": vec(s.position), "orientation": q}}  # fmt: skip
        out.append(dumps(pose))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_every_loop_message_is_what_the_dicts_make(tmp_path: Path, seed: int) -> None:
    """Random swarms (UAVs coming and going, ids up to 9999, one-way and held links, radio
    events): every per-loop message of the file is json.dumps of its dict and the radio graph
    is ``RadioGraph``'s, byte for byte."""
    import random

    from mcap.reader import make_reader

    from swarmnet.radio_graph import RadioGraph

    rng = random.Random(seed)
    pool = rng.sample(range(10_000), 40)
    path = tmp_path / "run.mcap"
    graph = RadioGraph()
    want: list[tuple[str, bytes]] = []
    with RunRecorder(path, {"name": "random"}) as rec:
        topics = {}
        for loop in range(25):
            t = (loop + 1) * 0.1
            ns = SIM_EPOCH_NS + round(t * 1e9)
            alive = rng.sample(pool, rng.randint(0, len(pool)))
            samples = [UavSample(u, *(tuple(rng.uniform(-50, 50) for _ in range(3))
                                      for _ in range(3))) for u in alive]  # fmt: skip
            if samples and rng.random() < 0.3:  # standing still: the pose's identity heading
                s = samples[0]
                samples[0] = UavSample(s.uav_id, s.position, (0.0, 0.0, 1.0), s.odom_position)
            # Tables name UAVs without a sample too (dead ones), and themselves.
            neighbours = {u: tuple(rng.sample(pool, rng.randint(0, 8))) for u in alive}
            heard = None
            if loop % 4:
                heard = {u: tuple(i for i in ids if rng.random() < 0.6)
                         for u, ids in neighbours.items()}  # fmt: skip
            if loop % 8 == 2:  # every neighbour heard: the recorder's shared-lists path
                heard = dict(neighbours)
            if loop % 7 == 3:
                a, b = sorted(pool[:3]), sorted(pool[3:9])
                detail = "partition [" + ",".join(map(str, a)) + "] [" + ",".join(map(str, b)) + "]"
                for d in (detail, f"blackout UAV {pool[0]}", "heal"):
                    rec.event(t, "radio", None, d)
                    graph.event(d)
            rec.loop(loop, t, samples, neighbours, heard)
            names = ["/swarm/states", "/swarm/neighbours", "/swarm/radio"]
            names += [f"/uav/{s.uav_id}/pose" for s in samples]
            msgs = _reference_messages(ns, loop, t, samples, neighbours, heard, graph)
            want += list(zip(names, msgs, strict=True))
    with path.open("rb") as f:
        got = [(c.topic, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
        topics = {topic for topic, _ in got}
    per_loop = [
        (topic, data)
        for topic, data in got
        if topic not in ("/swarm/events", "/swarm/scene", "/swarm/scenario")
    ]
    assert "/swarm/radio" in topics
    assert per_loop == want


def test_int_text_writes_what_str_writes() -> None:
    import numpy as np

    from swarmnet.record.numbers import int_text

    rng = np.random.default_rng(3)
    cases = [np.zeros(0, np.int64), np.array([0]), np.array([9, 10, 99, 100, 0, 10**12])]
    cases += [rng.integers(0, 10 ** rng.integers(1, 8), rng.integers(1, 500)) for _ in range(20)]
    for values in cases:
        text, starts = int_text(values)
        assert text == "".join(f"{v}," for v in values.tolist()).encode()
        assert starts.tolist() == [0, *np.cumsum([len(str(v)) + 1 for v in values.tolist()])]
        assert int_text(values, starts=False)[0] == text


def test_the_neighbours_message_of_any_lists_is_what_json_dumps_writes() -> None:
    """Empty lists first and last, heard of other owners than the table's, negative ids."""
    import json

    from swarmnet.record.link_keys import IdLists
    from swarmnet.record.loop_text import neighbours_json

    cases = [
        ({1: (), 2: (3, 1), 4: ()}, {1: (), 2: (3,), 4: ()}),
        ({1: (), 2: (3, 1), 4: ()}, {2: (1,)}),
        ({1: (-3,), 2: ()}, None),
        ({}, None),
    ]
    for table, heard in cases:
        entries = []
        for uav in sorted(table):
            entry: dict[str, Any] = {"id": uav, "ids": list(table[uav]), "count": len(table[uav])}
            if heard is not None:
                entry["heard"] = list(heard.get(uav, ()))
            entries.append(entry)
        want = json.dumps({"loop": 2, "t": 0.30000000000000004, "neighbours": entries},
                          separators=(",", ":"))  # fmt: skip
        got = neighbours_json(2, 0.30000000000000004, IdLists.from_mapping(table),
                              None if heard is None else IdLists.from_mapping(heard))  # fmt: skip
        assert got == want.encode()


@pytest.mark.parametrize(("seed", "size"), [(0, 9), (1, 9), (2, 40), (3, 40)])
def test_loops_that_repeat_their_lists_write_what_the_dicts_make(
    tmp_path: Path, seed: int, size: int
) -> None:
    """The recorder reuses the text of unchanged lists (``record.unchanged``): loops that
    repeat the loop before's tables and heard sets with new positions, radio events on such
    a loop, a UAV going non-finite and coming back, through both the dict (9 UAVs) and the
    array (40) paths: every message still json.dumps of its dict and ``RadioGraph``'s."""
    import math
    import random

    from mcap.reader import make_reader

    from swarmnet.radio_graph import RadioGraph

    rng = random.Random(seed)
    pool = sorted(rng.sample(range(10_000), size))
    path = tmp_path / "run.mcap"
    graph = RadioGraph()
    want: list[list[tuple[str, bytes]]] = []
    neighbours = {u: tuple(rng.sample(pool, rng.randint(0, 8))) for u in pool}
    heard: dict[int, tuple[int, ...]] | None = None
    repeats = 0
    with RunRecorder(path, {"name": "repeat"}) as rec:
        for loop in range(40):
            t = (loop + 1) * 0.1
            ns = SIM_EPOCH_NS + round(t * 1e9)
            if rng.random() < 0.3:  # new lists; otherwise the loop before's
                neighbours = {u: tuple(rng.sample(pool, rng.randint(0, 8))) for u in pool}
                heard = None if loop % 5 == 0 else {
                    u: tuple(i for i in ids if rng.random() < 0.7) for u, ids in neighbours.items()
                }  # fmt: skip
            elif heard is not None and rng.random() < 0.25:  # the same tables, new heard sets
                heard = {u: tuple(i for i in ids if rng.random() < 0.7)
                         for u, ids in neighbours.items()}  # fmt: skip
            elif rng.random() < 0.2:  # new tables, the same heard sets
                u = rng.choice(pool)
                neighbours = {**neighbours, u: (*neighbours[u], rng.choice(pool))}
            elif loop not in (11, 12, 13):
                repeats += 1
            samples = [UavSample(u, *(tuple(rng.uniform(-50, 50) for _ in range(3))
                                      for _ in range(3))) for u in pool]  # fmt: skip
            if loop in (11, 12):  # a diverged UAV: no point, no links, then back
                s = samples[2]
                samples[2] = UavSample(s.uav_id, (math.nan, 0.0, 0.0), s.velocity, s.odom_position)
            if loop % 9 == 4:
                detail = f"blackout UAV {pool[1]}"
                rec.event(t, "radio", None, detail)
                graph.event(detail)
            rec.loop(loop, t, samples, neighbours, heard)
            finite = [s for s in samples if math.isfinite(s.position[0])]
            msgs = _reference_messages(ns, loop, t, finite, neighbours, heard, graph)
            expected = [("/swarm/neighbours", msgs[1]), ("/swarm/radio", msgs[2])]
            if len(finite) == len(samples):  # (a NaN is null in the file, NaN in json.dumps)
                expected.append(("/swarm/states", msgs[0]))
                expected += [
                    (f"/uav/{s.uav_id}/pose", m) for s, m in zip(finite, msgs[3:], strict=True)
                ]
            want.append(expected)
    assert repeats >= 10
    with path.open("rb") as f:
        got = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]
    by_loop: dict[int, dict[str, bytes]] = {}
    for topic, log_time, data in got:
        by_loop.setdefault(round((log_time - SIM_EPOCH_NS) / 1e8) - 1, {})[topic] = data
    for loop, expected in enumerate(want):
        for topic, data in expected:
            assert by_loop[loop][topic] == data, (loop, topic)


def test_events_at_once_are_each_event_json() -> None:
    """``events_json``: the bytes of ``event_json`` per entry, also for an int time, 0.0 then
    -0.0 (equal, written apart), a bool or None UAV, newlines and non-ASCII in the detail."""
    from swarmnet.record.loop_text import event_json, events_json

    t = 1.5
    entries = [{"t": t, "kind": "joined", "uav_id": 3, "detail": "neighbour 4"}] * 3
    entries += [
        {"t": 0.0, "kind": "lost", "uav_id": None, "detail": 'a\n"é"'},
        {"t": -0.0, "kind": "lost", "uav_id": 2, "detail": ""},
        {"t": 2, "kind": "radio", "uav_id": None, "detail": "heal"},
        {"t": t, "kind": "k", "uav_id": True, "detail": "\\"},
        {"t": 1.5000000000000002, "kind": "k\n", "uav_id": 10**12, "detail": "x"},
    ]
    want = [event_json(e["t"], e["kind"], e["uav_id"], e["detail"]) for e in entries]
    assert events_json(entries) == want
    assert events_json([]) == []
    # A batch of plain entries only (float times, int or None ids) takes the one-format path.
    plain = [k for k, e in enumerate(entries) if type(e["t"]) is float and e["uav_id"] is not True]
    assert len(plain) == 6
    assert events_json([entries[k] for k in plain]) == [want[k] for k in plain]
    assert events_json([entries[0]]) == [want[0]]
