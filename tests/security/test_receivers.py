"""The receivers' own checks, for senders with valid credentials that lie (a compromised UAV,
a faulty radio): the issue's attacks replayed against the neighbour table, the hold and the
health they report. Pure objects, no network; the end-to-end replays are in
``test_attacks.py``.
"""

from __future__ import annotations

import io
import math

import pytest
from rich.console import Console

from swarmnet.config import load_scenario
from swarmnet.core.agent import FUTURE_TOLERANCE_S, SwarmAgent
from swarmnet.core.types import Odometry
from swarmnet.dashboard.monitor import SwarmMonitor
from swarmnet.dashboard.view import render
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import RadioParams
from swarmnet.radio.relay import MAX_FRAMES_PER_TICK, RadioRelay
from swarmnet.radio.release import ReleaseQueue
from swarmnet.runtime.assemble import TrajectoryAssembler
from swarmnet.runtime.inbox_guard import REJECTING, InboxHealth, bounded_hold, inbox_rejects
from swarmnet.scenario import Scenario
from swarmnet.sim import simulate
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import RxBatch, TruthState, TxFrame
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.validate import MAX_BATCH, MAX_SEQ, MAX_STAMP_S

NAV = load_scenario("worlds/nav_3d_5.toml", duration_s=3.0)


def _odom(uid: int, seq: int, stamp: float, x: float = 1.0) -> Odometry:
    return Odometry(uid, seq, stamp, (x, 0.0, 5.0), (0.0, 0.0, 0.0))


def _agent(scenario: Scenario = NAV) -> SwarmAgent:
    return SwarmAgent(0, scenario.swarm, None, None, scenario.altitude)


def test_one_packet_no_longer_pins_a_neighbour() -> None:
    """Issue: UAV 3 with seq 2^63-1 and stamp 1e10 survived prune(now=1e6) for good."""
    agent = _agent()
    agent.hear(_odom(3, MAX_SEQ, MAX_STAMP_S), 10.0)
    assert 3 not in agent.table and agent.rejected["future"] == 1
    # A plausible stamp with an absurd seq: taken (a new neighbour), but it expires by when it
    # was received, and the real UAV 3 is heard again right after.
    agent.hear(_odom(3, MAX_SEQ, 10.0), 10.0)
    assert agent.table[3].seq == MAX_SEQ
    timeout = NAV.swarm.neighbour_timeout_s
    agent.hear(_odom(3, 100, 10.5), 10.5)
    assert agent.table[3].seq == MAX_SEQ, "a lower seq is still ignored while the entry lives"
    agent.prune(10.0 + timeout + 0.01)
    assert 3 not in agent.table
    agent.hear(_odom(3, 105, 11.05), 11.05)
    assert agent.table[3].seq == 105


def test_stamps_outside_the_window_and_seq_jumps_are_refused() -> None:
    agent = _agent()
    timeout, dt = NAV.swarm.neighbour_timeout_s, NAV.swarm.loop_period_s
    agent.hear(_odom(1, 10, 5.0), 5.0)
    agent.hear(_odom(1, 10 + 3, 5.0 + 3 * dt), 5.0 + 3 * dt)  # three loops later: fine
    assert agent.table[1].seq == 13
    agent.hear(_odom(1, 10**6, 5.0 + 4 * dt), 5.0 + 4 * dt)  # a jump no sender can make
    agent.hear(_odom(2, 0, 5.0 - timeout - 0.01), 5.0)  # older than the timeout
    agent.hear(_odom(2, 0, 5.0 + FUTURE_TOLERANCE_S + 0.01), 5.0)  # from the future
    assert agent.table[1].seq == 13 and 2 not in agent.table
    assert agent.rejected == {"stale": 1, "future": 1, "seq_jump": 1}


def test_the_checks_never_fire_in_an_honest_run(monkeypatch: pytest.MonkeyPatch) -> None:
    """So ``swarm sim`` hashes stay what they were (and lockstep == sim still holds): under
    loss, delay and duplication not one entry of the simulated swarm is refused."""
    scenario = load_scenario(
        "worlds/nav_3d_5.toml",
        duration_s=8.0,
        overrides=["radio.loss.iid_p=0.3", "radio.delay.base_s=0.2", "radio.duplicate_p=0.2"],
    )
    refusals: list[str] = []
    checked = [0]
    original = SwarmAgent._refusal

    def spy(self: SwarmAgent, odom: Odometry, now: float) -> str | None:
        checked[0] += 1
        reason = original(self, odom, now)
        if reason is not None:
            refusals.append(reason)
        return reason

    monkeypatch.setattr(SwarmAgent, "_refusal", spy)
    # The reference engine runs the SwarmAgent objects the spy watches (the batch engine
    # gives the same run: tests/integration/test_sim_engines.py).
    result = simulate(scenario, engine="reference")
    assert result.metrics["radio"]["duplicated"] > 0 and checked[0] > 1000
    assert refusals == []


def test_a_flood_of_far_deliveries_no_longer_blinds_a_uav() -> None:
    """Issue: 64 batches of 1024 entries due at 1e10 filled UAV 2's hold; 784 real ones lost."""
    hold = bounded_hold(NAV)
    fake = tuple(_odom(1, s, 1.0) for s in range(MAX_BATCH))
    for b in range(64):
        hold.push(fake, (MAX_STAMP_S,) * len(fake), b, 1.0)
    assert len(hold) == 0 and hold.rejected["due_far"] == 64 * MAX_BATCH
    real = tuple(_odom(u, 10, 1.0) for u in (1, 3, 4))
    hold.push(real, (1.05,) * 3, 99, 1.0)
    assert [r.odometry.uav_id for r in hold.pop_due(1.05)] == [1, 3, 4]


def test_one_sender_cannot_take_the_hold_of_the_others() -> None:
    hold = bounded_hold(NAV)
    flood = tuple(_odom(1, s, 1.0) for s in range(5000))
    hold.push(flood, (1.5,) * len(flood), 0, 1.0)
    share = hold.per_sender
    assert len(hold) == share and hold.rejected["sender_full"] == 5000 - share
    hold.push((_odom(3, 0, 1.0), _odom(9, 0, 1.0)), (1.5, 1.5), 1, 1.0)  # 9 is not in the run
    assert hold.rejected["unknown_sender"] == 1
    released = hold.pop_due(1.5)
    assert sum(r.odometry.uav_id == 3 for r in released) == 1
    # Released entries free their sender's share again.
    hold.push((_odom(1, 0, 2.0),), (2.1,), 2, 2.0)
    assert len(hold) == 1


def test_an_honest_radio_fits_in_the_bounds() -> None:
    """Every frame of a sender within the bound, twice (duplicated), is held."""
    hold = bounded_hold(NAV)
    dt, ahead = NAV.swarm.loop_period_s, hold.max_ahead_s
    frames = math.floor(ahead / dt)
    for k in range(frames):
        hold.push((_odom(1, k, k * dt),) * 2, (k * dt + ahead,) * 2, k, k * dt)
    assert len(hold) == 2 * frames and not any(hold.rejected.values())


def test_a_uav_whose_inbox_is_refusing_says_so_and_the_dashboard_shows_it() -> None:
    agent, hold, codec_rejects = _agent(), ReleaseQueue(max_ahead_s=1.0), RejectCounter()
    hold.push((_odom(1, 0, 0.0),), (1e10,), 0, 0.0)
    agent.hear(_odom(3, 0, 1e10), 0.0)
    codec_rejects.decode(keys.rx("r", 0), b"\x00garbage", TruthState)
    refused = inbox_rejects(codec_rejects, hold, agent)
    assert refused["due_far"] == refused["future"] == 1 and refused.total() == 3
    health = InboxHealth(window_s=1.0)
    assert health.update(0, 0.0) is None
    assert health.update(3, 0.5) == REJECTING
    assert health.update(3, 1.2) == REJECTING and health.update(3, 1.6) is None
    # The truth message carries it; the dashboard shows it next to the UAV.
    bus = MemoryBus()
    monitor = SwarmMonitor(bus, "r", NAV, clock=lambda: 0.0)
    truth = TruthState(0, 5, 0.6, (1.0, 0.0, 5.0), (0.0, 0.0, 0.0), health=REJECTING)
    bus.put(keys.truth("r", 0), codec.encode(truth))
    console = Console(record=True, width=100, file=io.StringIO())
    console.print(render(monitor.snapshot(0.0)))
    (line,) = [ln for ln in console.export_text().splitlines() if ln.strip().startswith("0 ")]
    assert "rejecting" in line


def test_the_verdict_keeps_the_first_truth_of_a_loop_and_counts_a_differing_second() -> None:
    """A second sender on a UAV's truth key (only possible without access control, or from the
    UAV itself) cannot move what the verdict is computed from, and it shows."""
    assembled = TrajectoryAssembler(NAV)
    real = TruthState(3, 4, 0.5, (10.0, 0.0, 5.0), (1.0, 0.0, 0.0))
    forged = TruthState(3, 4, 0.5, (0.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    assert assembled.add(real)
    assert not assembled.add(real) and assembled.conflicts == 0  # a repeat is no conflict
    assert not assembled.add(forged) and assembled.conflicts == 1
    col = NAV.uav_ids.index(3)
    assert tuple(assembled.positions[4, col]) == real.position


def test_the_radio_refuses_unknown_senders_and_floods_and_never_crashes_on_one() -> None:
    """Issue: 20,000 frames as a UAV 7 that does not exist cost the radio 0.75 s of CPU; in
    lockstep a tick of 1,062 entries for one receiver made the radio exit (an oversize batch)."""
    bus = MemoryBus()
    relay = RadioRelay(
        bus, RadioChannel(RadioParams(), seed=1), "r", senders=frozenset(NAV.uav_ids),
        frames_per_tick=MAX_FRAMES_PER_TICK,
    )  # fmt: skip
    relay.start()
    got: list[int] = []
    bus.subscribe(keys.rx("r", 2), lambda _k, p: got.append(len(codec.decode(p, RxBatch).odometry)))
    for uid, count in ((7, 2000), (1, 1100), (2, 1)):
        for s in range(count):
            odom = _odom(uid, s, 0.0)
            bus.put(keys.tx_odom("r", uid), codec.encode(TxFrame(odom, odom.position)))
    relay.tick(0.0)  # lockstep's way: everything due now, in one batch per receiver
    assert got == [MAX_FRAMES_PER_TICK]
    assert relay.rejects.snapshot() == {"unknown_sender": 2000, "flood": 1100 - MAX_FRAMES_PER_TICK}
    assert 7 not in relay.positions, "a sender that does not exist is no receiver either"
