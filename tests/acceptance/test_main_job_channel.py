"""The main job's channel (``scripts/main.sh``): the radio is seen at work, the swarm still arrives.

The ``--set`` lines are read from ``scripts/main.sh`` itself, so this tests the channel the
main job flies. ``swarm sim`` stands in for ``swarm run`` (same channel model and relay); the
real ``scripts/main.sh --headless`` was run by hand (figures in docs/radio.md).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from swarmnet.config import load_scenario
from swarmnet.sim import simulate

ROOT = Path(__file__).resolve().parents[2]


def main_job_channel() -> list[str]:
    """The ``--set KEY=VALUE`` overrides of ``scripts/main.sh``, in order."""
    text = (ROOT / "scripts" / "main.sh").read_text()
    sets = re.findall(r"--set '([^']+)'", text)
    assert sets, "scripts/main.sh has no --set lines"
    return sets


def test_main_job_channel_is_not_the_ideal_one() -> None:
    scenario = load_scenario(ROOT / "worlds" / "forest9_3d.toml", overrides=main_job_channel())
    radio = scenario.radio
    assert radio.model == "ramp" and radio.range_m < 50
    assert radio.loss.iid_p > 0 and radio.burst.bad_fraction > 0
    assert radio.delay.base_s > 0 and radio.delay.jitter != "none"
    # ... while the scenario file (the thesis acceptance's) keeps the ideal channel.
    ideal = load_scenario(ROOT / "worlds" / "forest9_3d.toml").radio
    assert ideal.model == "disk" and ideal.loss.iid_p == 0 and ideal.delay.base_s == 0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "fidelity"), [(1, "kinematic"), (2, "kinematic"), (1, "multirotor")]
)
def test_main_job_reaches_the_goal_safely_through_its_radio(seed: int, fidelity: str) -> None:
    scenario = load_scenario(
        ROOT / "worlds" / "forest9_3d.toml",
        seed=seed,
        fidelity=fidelity,
        overrides=main_job_channel(),
    )
    metrics = simulate(scenario).metrics
    radio = metrics["radio"]
    dropped = sum(v for k, v in radio.items() if k.startswith("dropped_"))
    # The radio at work: a fifth of the packets lost, by distance, i.i.d. and in bursts.
    assert dropped > 0.15 * radio["sent"]
    assert radio["dropped_loss"] > 0 and radio["dropped_burst"] > 0
    # ... and the swarm does its job: every UAV at the goal, no collision, no penetration.
    assert metrics["goal"]["reached"] == 9
    assert metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0
