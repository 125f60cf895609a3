"""The run's radio counters are each shard's final ones, however late those cross the router
after the shard's exit (the launcher used to give them 0.2 s, or less when anything else was
queued, and a loaded CI host's lockstep run then reported a second of decisions short)."""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from swarmnet.config import load_scenario
from swarmnet.runtime.children import Child
from swarmnet.runtime.launcher import Launcher, LaunchOptions
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RadioStats, UavStats

ROOT = Path(__file__).resolve().parents[2]


class _Bus(MemoryBus):
    """A MemoryBus that takes the launcher's liveliness subscriptions (not tested here)."""

    def subscribe_alive(self, key_expr: str, on_put: Any, on_delete: Any) -> None:
        return None


def _launcher(radio_exit: int | None) -> tuple[Launcher, _Bus]:
    scenario = load_scenario(ROOT / "worlds" / "nav_planar_5.toml")
    launcher = Launcher(scenario, LaunchOptions(("nav_planar_5",)))
    bus = _Bus()
    launcher._subscribe(bus)  # type: ignore[arg-type]  # the launcher's bus is a ZenohBus
    launcher.services["radio"] = Child("radio", [], returncode=radio_exit)
    return launcher, bus


def _stats(launcher: Launcher, bus: MemoryBus, seq: int, sent: int, *, final: bool) -> None:
    stats = RadioStats(seq, 0.1 * seq, (("sent", sent),), final=final)
    bus.put(keys.radio_stats(launcher.run_id), codec.encode(stats))


def _queued_noise(launcher: Launcher, bus: MemoryBus) -> None:
    # A periodic radio message and a UAV's report already queued: the inbox is not empty.
    _stats(launcher, bus, 1, 8700, final=False)
    uav = UavStats(0, 300, 30.0, pid=1, loops=300, overruns=0, final=True)
    bus.put(keys.uav_stats(launcher.run_id, 0), codec.encode(uav))


def test_a_late_final_of_a_radio_that_ended_by_itself_is_waited_for() -> None:
    launcher, bus = _launcher(radio_exit=0)
    _queued_noise(launcher, bus)
    late = threading.Timer(0.6, _stats, (launcher, bus, 2, 9000), {"final": True})
    late.start()
    try:
        launcher._await_radio_finals()
    finally:
        late.cancel()
        late.join(5.0)
    merged = launcher.radio.merged()
    assert merged is not None and merged.final
    assert dict(merged.counters) == {"sent": 9000}


def test_a_radio_that_was_killed_is_not_waited_for() -> None:
    launcher, bus = _launcher(radio_exit=-9)
    _queued_noise(launcher, bus)
    began = launcher.clock.elapsed()
    launcher._await_radio_finals()
    assert launcher.clock.elapsed() - began < 1.0
    merged = launcher.radio.merged()
    assert merged is not None and dict(merged.counters) == {"sent": 8700}
