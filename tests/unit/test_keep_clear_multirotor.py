"""The clearance rule on a vehicle that cannot stop at once (issue 12, session 15).

A real multirotor flies each loop's step through its MPC tracker: it answers late and brakes
at its acceleration limit, so a step that closes by half the gap a loop (the ideal tracker's
share) carries it deep into the clearance. With ``braking_mps2`` and ``response_s`` the share
is a speed the vehicle can still stop from; these tests fly a ``MultirotorVehicle`` on the
rule's steps and measure how close it gets.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from swarmnet.config.load import MULTIROTOR_RESPONSE_S, load_scenario
from swarmnet.core.flight import MultirotorVehicle
from swarmnet.core.flight_params import FlightParams
from swarmnet.core.mpc_params import PRESETS
from swarmnet.core.neighbour_forces import Neighbour, keep_clear
from swarmnet.core.params import SeparationParams
from swarmnet.errors import ConfigError

CLEAR = SeparationParams().clearance_m
TOUCH = 2 * 0.35  # two radii of the default UAV
RATE = 10.0
A_MAX = PRESETS[FlightParams().preset][0].a_max
BRAKING = RATE**2 / (2.0 * (A_MAX / 2.0))  # the scenario loader's braking_mps2 for multirotor
LAG = 0.25 * RATE  # its response_s, in loops


def _fly(
    start_gap: float, want: float, braking: float, lag: float, leader_brakes_at: float | None
) -> float:
    """Fly a multirotor toward a neighbour ``start_gap`` m ahead (along x), asking every loop
    for a step of ``want`` m/loop toward it, bounded by ``keep_clear``; the neighbour either
    hovers or (``leader_brakes_at`` s) flies away at the same speed and then stops at the
    preset's limit. The closest distance reached, m."""
    me = MultirotorVehicle(FlightParams(), (0.0, 0.0, 5.0), seed=1)
    lead_x, lead_v = start_gap, 0.0
    if leader_brakes_at is not None:
        lead_v = want * RATE
    closest = math.inf
    for k in range(120):
        t = k / RATE
        p = me.position
        nb = Neighbour(1, (lead_x - p[0], 0.0, 0.0), (lead_v / RATE, 0.0, 0.0))
        step = keep_clear((want, 0.0, 0.0), [nb], CLEAR, (0.0, 0.0), braking, lag)
        me.fly_to((p[0] + step[0], p[1] + step[1], 5.0), (step[0] * RATE, step[1] * RATE, 0.0))
        me.advance(1.0 / RATE)
        if leader_brakes_at is not None and t >= leader_brakes_at:
            stop = min(A_MAX / RATE, lead_v)
            lead_x += (lead_v - stop / 2.0) / RATE
            lead_v -= stop
        else:
            lead_x += lead_v / RATE
        closest = min(closest, abs(lead_x - me.position[0]))  # flying through is 0 on the way
    return closest


def test_the_ideal_share_carries_a_multirotor_into_its_neighbour() -> None:
    # The control: without braking the rule trusts the tracker to stop at once, and it
    # flies on through the neighbour it was told to stop short of.
    assert _fly(4.0, 0.2, 0.0, 0.0, None) < TOUCH


def test_a_multirotor_stops_short_of_a_hovering_neighbour() -> None:
    # Measured 0.97 m: inside the clearance by the tracker's overshoot (it flies a held
    # step ~13 % fast), 0.27 m short of touching. Without the lag the share is too late.
    for want in (0.1, 0.2):
        closest = _fly(4.0, want, BRAKING, LAG, None)
        assert TOUCH + 0.2 < closest < CLEAR + 0.6, (want, closest)
    assert _fly(4.0, 0.2, BRAKING, 0.0, None) < TOUCH


def test_a_multirotor_following_a_neighbour_that_brakes_hard_keeps_clear() -> None:
    # Close behind a neighbour flying away at 2 m/s, which then brakes at the preset's limit.
    for gap in (2.0, 3.0):
        assert _fly(gap, 0.2, BRAKING, LAG, 3.0) > TOUCH + 0.2, gap
        assert _fly(gap, 0.2, 0.0, 0.0, 3.0) < TOUCH
        assert _fly(gap, 0.2, BRAKING, 0.0, 3.0) < TOUCH


def test_the_loader_gives_a_multirotor_its_lag_and_takes_a_scenario_s_own(tmp_path: Path) -> None:
    world = str(Path(__file__).parents[2] / "worlds" / "nav_planar_5.toml")
    assert load_scenario(world, fidelity="kinematic").swarm.response_s == 0.0
    assert load_scenario(world, fidelity="multirotor").swarm.response_s == MULTIROTOR_RESPONSE_S
    own = tmp_path / "own.toml"
    own.write_text(Path(world).read_text() + "\n[swarm]\nresponse_s = 0.4\n")
    assert load_scenario(own, fidelity="multirotor").swarm.response_s == 0.4
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(world).read_text() + "\n[swarm]\nresponse_s = -1.0\n")
    with pytest.raises(ConfigError, match=r"swarm\.response_s.*-1\.0"):
        load_scenario(bad)
