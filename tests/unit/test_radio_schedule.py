"""Scheduled radio events: parsing with key paths, and the relay applying them by stamp."""

from __future__ import annotations

import pytest

from swarmnet.core.types import Odometry
from swarmnet.errors import ConfigError
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import RadioParams
from swarmnet.radio.relay import RadioRelay
from swarmnet.radio.relay_decide import LINK_KEYS
from swarmnet.radio.schedule import RadioEvent, ScheduleCursor, parse_schedule
from swarmnet.transport import codec, keys, validate
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RadioControl, RxBatch, TxFrame
from swarmnet.transport.rejects import RejectCounter

RADIO = RadioParams()


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"t_s": 1.0, "action": "heal"}, None),
        ({"t_s": -1, "action": "heal"}, "radio_schedule[1].t_s: must be >= 0, got -1"),
        ({"t_s": 1, "action": "nap"}, "radio_schedule[1].action: must be one of"),
        ({"t_s": 1, "action": "partition"}, "radio_schedule[1].groups: missing"),
        ({"t_s": 1, "action": "partition", "groups": [[0, 9]]}, "groups[0][1]: no UAV 9"),
        ({"t_s": 1, "action": "partition", "groups": [[0], [0]]}, "more than one group"),
        ({"t_s": 1, "action": "blackout", "uav": "a"}, "radio_schedule[1].uav: must be a UAV"),
        ({"t_s": 1, "action": "heal", "uav": 1}, "radio_schedule[1].uav: not used"),
        ({"t_s": 1, "action": "set", "changes": {"loss.iid_p": 2}}, "changes.loss.iid_p: must"),
        ({"t_s": 1, "action": "set", "changes": {"nope": 2}}, "changes.nope: unknown key"),
    ],
)
def test_schedule_errors_name_the_key_path(table: dict[str, object], message: str | None) -> None:
    first = {"t_s": 0.0, "action": "heal"}
    if message is None:
        assert len(parse_schedule([first, table], RADIO, range(4))) == 2
        return
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_schedule([first, table], RADIO, range(4))


def test_schedule_is_time_ordered_and_nested_changes_flatten() -> None:
    events = parse_schedule(
        [
            {"t_s": 5.0, "action": "set", "changes": {"loss": {"iid_p": 0.2}}},
            {"t_s": 1.0, "action": "blackout", "uav": 2},
        ],
        RADIO,
        range(3),
    )
    assert [e.action for e in events] == ["blackout", "set"]
    assert events[1].changes == (("loss.iid_p", 0.2),)
    cursor = ScheduleCursor(events)
    assert cursor.due(0.5) == [] and cursor.due(200 * 0.025) == list(events)


def _frame(uav: int, k: int, t: float) -> bytes:
    p = (float(uav), 0.0, 5.0)
    return codec.encode(TxFrame(Odometry(uav, k, t, p, (0.0, 0.0, 0.0)), p))


def _relay(schedule: tuple[RadioEvent, ...]) -> tuple[MemoryBus, RadioRelay, list[str], dict]:  # type: ignore[type-arg]
    bus = MemoryBus()
    heard: dict[int, list[int]] = {0: [], 1: []}
    for uav in heard:
        bus.subscribe(
            keys.rx("t", uav),
            lambda _k, p, uav=uav: heard[uav].extend(
                o.uav_id for o in codec.decode(p, RxBatch).odometry
            ),
        )
    log: list[str] = []
    relay = RadioRelay(
        bus,
        RadioChannel(RADIO, seed=1),
        "t",
        schedule=schedule,
        on_event=lambda t, e, err, src: log.append(f"{t:g} {src} {e.describe()} {err}"),
    )
    relay.start()
    return bus, relay, log, heard


def test_relay_applies_the_schedule_by_stamp_and_counts_per_link() -> None:
    schedule = (RadioEvent(1.0, "partition", ((0,), (1,))), RadioEvent(2.0, "heal"))
    bus, relay, log, heard = _relay(schedule)
    for k in range(30):
        t = k * 0.1
        bus.put(keys.tx_odom("t", 0), _frame(0, k, t))
        bus.put(keys.tx_odom("t", 1), _frame(1, k, t))
        relay.tick(t)
    assert len(heard[0]) == 20 and len(heard[1]) == 20  # loops 0-9 and 20-29
    assert log == ["1 schedule partition [0] [1] None", "2 schedule heal None"]
    counts = dict(zip(LINK_KEYS, relay.links[(0, 1)], strict=True))
    assert counts["sent"] == 30 and counts["delivered"] == 20
    assert counts["dropped_partition"] == 10
    assert sum(c[0] for c in relay.links.values()) == relay.channel.counters["sent"]


def test_live_control_applies_at_the_next_tick_and_refusals_change_nothing() -> None:
    bus, relay, log, heard = _relay(())
    relay.apply(RadioEvent(0.0, "set", changes=(("range_m", -1.0),)), "ctl 7")
    relay.apply(RadioEvent(0.0, "blackout", uav=1), "ctl 8")
    bus.put(keys.tx_odom("t", 0), _frame(0, 0, 0.0))
    bus.put(keys.tx_odom("t", 1), _frame(1, 0, 0.0))
    relay.tick(0.0)
    assert log[0].startswith("0 ctl 7 set range_m=-1.0 range_m: must be > 0")
    assert log[1] == "0 ctl 8 blackout UAV 1 None"
    assert relay.channel.params.range_m == 50.0
    assert relay.channel.counters["dropped_blackout"] == 2  # 1 neither sends nor hears
    assert heard == {0: [], 1: []}


def test_radio_control_round_trips_and_is_held_to_the_ctl_key() -> None:
    msg = RadioControl(5, 0.0, "set", changes=(("delay.base_s", 0.2), ("model", "ramp")))
    assert codec.decode(codec.encode(msg)) == msg
    with pytest.raises(validate.Rejected):
        codec.encode(RadioControl(1, 0.0, "nap"))
    rejects = RejectCounter()
    assert rejects.decode(keys.tx_odom("t", 1), codec.encode(msg)) is None
    assert rejects.decode(keys.radio_ctl("t"), codec.encode(msg)) == msg
