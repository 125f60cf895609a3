"""The launcher's truth intake: kept by the transport (polled, no handler), taken at every
step of its loop, and none dropped however long it goes between two takes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from swarmnet.config import load_scenario
from swarmnet.runtime.launch_messages import truth_capacity
from swarmnet.runtime.launcher import Launcher, LaunchOptions
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import TruthState

ROOT = Path(__file__).resolve().parents[2]


class _Bus(MemoryBus):
    """A MemoryBus that takes the launcher's liveliness subscriptions (tokens are not what is
    tested here)."""

    def subscribe_alive(self, key_expr: str, on_put: Any, on_delete: Any) -> None:
        return None


def _subscribed() -> tuple[Launcher, _Bus]:
    scenario = load_scenario(ROOT / "worlds" / "nav_planar_5.toml")
    launcher = Launcher(scenario, LaunchOptions(("nav_planar_5",)))
    bus = _Bus()
    launcher._subscribe(bus)  # type: ignore[arg-type]  # the launcher's bus is a ZenohBus
    return launcher, bus


def _put_truths(launcher: Launcher, bus: MemoryBus, loops: range) -> None:
    for k in loops:
        for uid in launcher.scenario.uav_ids:
            truth = TruthState(uid, k, 0.1 * k, (1.0 * uid, 2.0, 5.0), (0.5, 0.0, 0.0))
            bus.put(keys.truth(launcher.run_id, uid), codec.encode(truth))


def test_every_step_takes_the_truths_that_came_before_it() -> None:
    launcher, bus = _subscribed()
    ids = launcher.scenario.uav_ids
    _put_truths(launcher, bus, range(3))
    assert launcher.assembled.latest == {}  # kept by the transport, not handled on arrival
    assert launcher._step(0.0)
    assert {u: t.seq for u, t in launcher.assembled.latest.items()} == dict.fromkeys(ids, 2)
    _put_truths(launcher, bus, range(3, 4))
    assert launcher._step(0.0)
    assert {u: t.seq for u, t in launcher.assembled.latest.items()} == dict.fromkeys(ids, 3)


def test_a_whole_runs_truths_wait_for_one_take() -> None:
    launcher, bus = _subscribed()
    loops = launcher.scenario.loops
    _put_truths(launcher, bus, range(loops))
    launcher._drain(0.0)
    assert len(launcher.archive.truths) == loops * len(launcher.scenario.uav_ids)
    assert launcher.assembled.missing() == 0


def test_the_kept_truths_grow_with_the_swarm_and_the_run() -> None:
    assert truth_capacity(64, 300) == 38_400  # twice every truth of the run
    assert truth_capacity(1, 10) == 256  # never below the transport's usual ring
