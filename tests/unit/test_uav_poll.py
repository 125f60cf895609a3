"""When a realtime UAV polls its radio batches, and how it turns back to a handler.

A UAV polls (``swarmnet.runtime.uav_poll``) only when nothing can be sent ahead: a radio
without delay, jitter, propagation term or bitrate queue, and no scheduled change to one; and
it takes a handler again as soon as a polled batch has to be held (a delay set live), so held
entries wake the loop at their delivery time again (issue 13).
"""

from __future__ import annotations

from dataclasses import replace

import pytest

from swarmnet.config import load_scenario
from swarmnet.core.types import Odometry
from swarmnet.radio.schedule import RadioEvent
from swarmnet.runtime.uav import UavProcess
from swarmnet.runtime.uav_config import UavConfig
from swarmnet.runtime.uav_poll import polls_radio
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch

WORLD = "worlds/nav_3d_5.toml"


def test_a_radio_without_delay_is_polled_in_realtime_only() -> None:
    scenario = load_scenario(WORLD)
    assert polls_radio(scenario, lockstep=False)
    assert not polls_radio(scenario, lockstep=True)


@pytest.mark.parametrize(
    "override",
    [
        "radio.delay.base_s=0.02",
        'radio.delay.jitter="uniform"',
        "radio.delay.propagation_mps=299792458",
        "radio.queue.bitrate_bps=1000000",
    ],
)
def test_any_delay_keeps_the_handler(override: str) -> None:
    overrides = [override]
    if "jitter=" in override:
        overrides.append("radio.delay.jitter_s=0.01")
    assert not polls_radio(load_scenario(WORLD, overrides=overrides), lockstep=False)


def test_a_scheduled_delay_keeps_the_handler_and_other_events_do_not() -> None:
    scenario = load_scenario(WORLD)
    loss = RadioEvent(5.0, "set", changes=(("loss.iid_p", 0.2),))
    delay = RadioEvent(9.0, "set", changes=(("delay.base_s", 0.2),))
    assert polls_radio(replace(scenario, schedule=(loss,)), lockstep=False)
    assert not polls_radio(replace(scenario, schedule=(loss, delay)), lockstep=False)


def _process(bus: MemoryBus) -> UavProcess:
    scenario = load_scenario(WORLD, uavs=40, duration_s=2.0)  # a column agent's swarm size
    return UavProcess(scenario, 0, bus, UavConfig(run="poll"))  # type: ignore[arg-type]


def _batch(seq: int, due: float, stamp: float = 1.0) -> bytes:
    entries = tuple(Odometry(k, seq, stamp, (float(k), 0.0, 5.0), (0.0, 0.0, 0.0)) for k in (1, 2))
    return codec.encode(RxBatch(0, seq, stamp, entries, (due, due)))


def test_polled_batches_are_taken_in_and_a_held_one_brings_the_handler_back() -> None:
    bus = MemoryBus()
    uav = _process(bus)
    key = keys.rx("poll", 0)
    uav.polled = bus.subscribe_polled(key)
    # Due on arrival: taken in at the loop's wake-up, delivered, still polled.
    bus.put(key, _batch(1, due=1.0))
    uav._take_polled(1.05)
    heard: list = []
    uav.radio.collect(1.05, heard)
    assert sum(len(chunk[0].ids) for chunk in heard) == 2
    assert uav.polled is not None
    # Sent ahead (due after the wake-up): held, and from now on a handler takes batches in.
    bus.put(key, _batch(2, due=1.5, stamp=1.1))
    uav._take_polled(1.12)
    assert uav.polled is None
    assert uav.radio.held.next_due() == pytest.approx(1.5)
    uav.radio.live = True
    before = len(uav.radio.held)
    now = uav.clock.now()  # the handler stamps arrival on the process's clock
    bus.put(key, _batch(3, due=now + 0.5, stamp=now))  # MemoryBus: the handler runs in put
    assert len(uav.radio.held) == before + 2
    bus.close()
