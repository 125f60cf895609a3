"""The default clearance: the two bodies plus six standard deviations of a pair's odometry
drift, within 1.0 m and 90 % of the safety distance; a clearance the scenario sets is kept."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from conftest import run_swarm

from swarmnet.config import load_scenario
from swarmnet.config.clearance import CLEARANCE_SIGMAS, default_clearance_m
from swarmnet.core.params import OdometryParams, SeparationParams

ROOT = Path(__file__).resolve().parents[2]
WORLD = ROOT / "worlds" / "nav_planar_5.toml"


def _clearance(*overrides: str) -> float:
    return load_scenario(WORLD, overrides=overrides).swarm.separation.clearance_m


def test_the_default_allows_for_the_bodies_and_six_sigmas_of_a_pair_s_drift() -> None:
    expected = 2 * 0.35 + CLEARANCE_SIGMAS * math.sqrt(2.0) * 0.05
    assert CLEARANCE_SIGMAS == 6.0
    assert _clearance() == pytest.approx(expected) == pytest.approx(1.1243, abs=1e-4)
    assert _clearance("odometry.position_sigma_m=0.08") == pytest.approx(0.7 + 6 * 0.08 * 2**0.5)
    assert _clearance("uav_radius_m=0.5") == pytest.approx(1.0 + 6 * 0.05 * 2**0.5)


def test_without_drift_the_default_stays_at_the_separation_default() -> None:
    assert _clearance("odometry.position_sigma_m=0") == SeparationParams.clearance_m == 1.0
    assert default_clearance_m(0.2, OdometryParams(position_sigma_m=0.01), 1.6) == 1.0


@pytest.mark.parametrize("value", ["1.0", "0.8", "0"])
def test_a_clearance_the_scenario_sets_is_taken_as_given(value: str) -> None:
    assert _clearance(f"swarm.separation.clearance_m={value}") == float(value)
    # ... also where the default could not be used at all.
    noisy = ("odometry.position_sigma_m=0.2", f"swarm.separation.clearance_m={value}")
    assert _clearance(*noisy) == float(value)


def test_the_default_stays_below_the_safety_distance() -> None:
    # 0.7 + 6 * sqrt(2) * 0.11 = 1.63: past the 1.6 m safety distance, held at 90 % of it.
    assert _clearance("odometry.position_sigma_m=0.11") == pytest.approx(0.9 * 1.6)
    assert _clearance("uav_radius_m=3") == pytest.approx(0.9 * 1.6)
    wider = ("odometry.position_sigma_m=0.11", "swarm.separation.safety_distance_m=2")
    assert _clearance(*wider) == pytest.approx(0.7 + 6 * 0.11 * 2**0.5)


def test_swarm_check_shows_the_clearance_the_run_will_keep() -> None:
    proc = run_swarm("check", "nav_planar_5", timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "clearance 1.12 m" in proc.stdout
