"""``swarm sim`` builds its start-up heap without the garbage collector running over it."""

from __future__ import annotations

import gc
import json
from pathlib import Path

from probes import probe

from cli.start_up_heap import StartUpHeap


def test_the_collector_is_off_while_building_and_on_for_the_loop() -> None:
    assert gc.isenabled()
    frozen = gc.get_freeze_count()
    with StartUpHeap() as heap:
        assert not gc.isenabled()
        kept = [[] for _ in range(1000)]  # noqa: F841  (objects the freeze takes)
        heap.loop_starts()
        assert gc.isenabled()
        assert gc.get_freeze_count() > frozen
    assert gc.isenabled()
    assert gc.get_freeze_count() == frozen  # given back to the collector


def test_a_failed_start_up_gives_the_collector_back() -> None:
    try:
        with StartUpHeap():
            raise RuntimeError("the scenario did not load")
    except RuntimeError:
        pass
    assert gc.isenabled()


def test_a_collector_turned_off_by_the_caller_stays_off() -> None:
    gc.disable()
    try:
        with StartUpHeap() as heap:
            heap.loop_starts()
            assert not gc.isenabled()
        assert not gc.isenabled()
    finally:
        gc.enable()
        gc.unfreeze()


# Counts the collections a `swarm sim` process makes, by generation.
_PROBE = """
import gc, json, sys
counts = [0, 0, 0]
gc.callbacks.append(lambda phase, info: phase == "stop" and counts.__setitem__(
    info["generation"], counts[info["generation"]] + 1))
import cli.main
code = cli.main.main(sys.argv[1:])
print(json.dumps({"code": code, "counts": counts}))
"""


def test_swarm_sim_never_collects_its_start_up_heap(tmp_path: Path) -> None:
    """Before: 67-68 collections in forest9_3d's 120 s (5-6 of the older generations, 14-25
    ms), nearly all of them during the imports; now the young generation's few in the loop."""
    for extra in ((), ("--fidelity", "multirotor")):
        out = tmp_path / "-".join(("run", *extra))
        args = ["sim", "forest9_3d", "--duration", "2", "--quiet", "--out", str(out), *extra]
        report = json.loads(probe(_PROBE, *args, timeout=120).strip().splitlines()[-1])
        assert report["code"] == 0
        young, middle, old = report["counts"]
        assert middle == old == 0, report
        assert young <= 15, report
