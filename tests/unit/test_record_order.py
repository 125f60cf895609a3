"""A lockstep recording's bytes do not depend on the order its messages arrive in
(``swarmnet.runtime.record_order``); a realtime one keeps the arrival order.

The recorder driven through its inbox (what its Zenoh handlers put there), no Zenoh: the same
truths, events and radio stats of two shards, in arrival orders that differ within what the
lockstep clock allows (a loop's events and stats before the truths three loops later).
"""

from __future__ import annotations

import random
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.exit_codes import EXIT_OK
from swarmnet.record import read_run
from swarmnet.runtime.record_order import ORDER_MARGIN_LOOPS, TickOrder, order_key
from swarmnet.runtime.recorder import RecordConfig, RecorderProcess
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RadioStats, RunEvent, TruthState

WORLD = Path(__file__).resolve().parents[2] / "worlds" / "nav_3d_5.toml"
SCENARIO = load_scenario(WORLD, overrides=["duration_s=2"])
DT = SCENARIO.swarm.loop_period_s


def _stats(seq: int, t: float, delivered: int, final: bool = False) -> RadioStats:
    return RadioStats(seq, t, counters=(("delivered", delivered), ("sent", delivered + 1)),
                      final=final)  # fmt: skip


def _arrivals(rng: random.Random | None) -> list[object]:
    """The run's messages, each at a place in arrival order: a loop's truths at the loop (UAVs
    shuffled), events and stats at their stamp's loop, moved by up to a loop earlier or two
    later (fewer than ``ORDER_MARGIN_LOOPS``), each radio shard's in the order it sent them.
    ``rng`` None: everything in its canonical place."""
    placed: list[tuple[float, int, object]] = []
    for k in range(SCENARIO.loops):
        for uid in SCENARIO.uav_ids:
            heard = tuple(u for u in SCENARIO.uav_ids if u != uid and k > 3)
            truth = TruthState(uid, k, DT * (k + 1), (float(uid), 0.1 * k, 5.0), (1.0, 0.0, 0.0),
                               neighbour_ids=heard)  # fmt: skip
            placed.append((k + (rng.random() * 0.5 if rng else uid * 0.01), len(placed), truth))
    others: list[tuple[float, object]] = [
        (0.45, RunEvent(0, 0.45, "dropped", 2, "uav 2 late")),
        (1.0, RunEvent(0, 1.0, "radio", None, "shard 0 t=1 s: blackout")),
        (1.0, RunEvent(1, 1.0, "lost", 3, "uav 3 token gone")),
    ]
    for shard in (0, 1):
        for seq, t in enumerate((0.9, 1.9)):
            others.append((t, (shard, _stats(seq, t, 100 * (seq + 1) + shard))))
        others.append((1.9, (shard, _stats(2, 1.9, 200 + shard, final=True))))
    last: dict[int, float] = {}
    for t, item in others:
        at = t / DT + (rng.uniform(-1.0, ORDER_MARGIN_LOOPS - 1.0) if rng else 0.5)
        if isinstance(item, tuple):  # one shard's messages come in the order it sent them
            at = last[item[0]] = max(at, last.get(item[0], at))
        placed.append((at, len(placed), item))
    return [item for _, _, item in sorted(placed, key=lambda p: (p[0], p[1]))]


def _record(tmp_path: Path, name: str, items: list[object], clock: str = "lockstep") -> bytes:
    rec = RecorderProcess(SCENARIO, MemoryBus(), RecordConfig("r", tmp_path / name, clock=clock))  # type: ignore[arg-type]
    for item in items:
        rec.inbox.put(item)
    assert rec._loop() == EXIT_OK
    recorder = rec._open(None)
    rec._flush(recorder, everything=True)
    if rec._order is not None:
        rec._write_held(recorder, rec._order.rest())
    recorder.close()
    return (tmp_path / name / "run.mcap").read_bytes()


def test_a_lockstep_recording_is_the_same_bytes_whatever_the_arrival_order(
    tmp_path: Path,
) -> None:
    canonical = _record(tmp_path, "canonical", _arrivals(None))
    for seed in range(8):
        assert _record(tmp_path, f"seed{seed}", _arrivals(random.Random(seed))) == canonical, seed
    data = read_run(tmp_path / "canonical" / "run.mcap")
    assert len(data.loops) == SCENARIO.loops
    kinds = [e["kind"] for e in data.events]
    assert {"dropped", "radio", "lost"} <= set(kinds)
    # The two shards' counters summed in (time, shard, seq) order.
    assert [(t, c["delivered"]) for t, c in data.radio_stats] == [
        (0.9, 100), (0.9, 201), (1.9, 301), (1.9, 301), (1.9, 401), (1.9, 401)
    ]  # fmt: skip


def test_a_realtime_recording_keeps_the_arrival_order(tmp_path: Path) -> None:
    """Realtime runs are written as before: the order of arrival shows in the file."""
    files = {_record(tmp_path, f"rt{seed}", _arrivals(random.Random(seed)), "realtime")
             for seed in range(3)}  # fmt: skip
    assert len(files) > 1


def test_the_order_key_ignores_arrival_and_puts_events_first() -> None:
    order = TickOrder()
    stats = (1, _stats(4, 0.5, 10))
    event = RunEvent(7, 0.5, "radio", None, "x")
    late = RunEvent(0, 0.7, "dropped", 1, "y")
    for item in (late, stats, event):
        order.hold(item)
    assert order.due(0.5) == [event, stats] and len(order) == 1
    assert order_key(event) < order_key(stats) < order_key(late)
    assert not order.radio_done() and order.radio_heard()
    order.hold((1, _stats(5, 0.8, 12, final=True)))
    assert order.radio_done()
    assert order.rest() == [late, (1, _stats(5, 0.8, 12, final=True))] and len(order) == 0
