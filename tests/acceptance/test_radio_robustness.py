"""The swarm under a degraded radio (issue 5): loss and delay slow nothing down, break nothing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.sim import SimResult, simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"
LOSSY = ["radio.loss.iid_p=0.3", "radio.delay.base_s=0.2"]


def arrival_s(r: SimResult, within_m: float = 5.0) -> float:
    """When every UAV was first within ``within_m`` of the goal."""
    g = np.asarray(r.scenario.goal.position)
    worst = np.linalg.norm(r.positions - g, axis=2).max(axis=1)
    assert (worst < within_m).any(), "never all near the goal"
    return float(r.t[np.argmax(worst < within_m)])


@pytest.mark.slow
@pytest.mark.parametrize(
    ("seed", "fidelity"), [(s, "kinematic") for s in range(1, 6)] + [(1, "multirotor")]
)
def test_nav_3d_5_with_30_percent_loss_and_200_ms_delay(seed: int, fidelity: str) -> None:
    r = simulate(
        load_scenario(WORLDS / "nav_3d_5.toml", seed=seed, fidelity=fidelity, overrides=LOSSY)
    )
    assert r.metrics["radio"]["dropped_loss"] > 0.25 * r.metrics["radio"]["sent"]
    assert r.metrics["goal"]["reached_all"]
    assert r.metrics["goal"]["distance_spread_m"] < 1.0
    assert r.metrics["collisions"] == 0


@pytest.mark.parametrize("delay_s", [0.1, 0.2])
def test_delay_does_not_slow_the_swarm(delay_s: float) -> None:
    """Neighbours are carried forward to now and damping acts on what alignment carries, so
    a radio delay of one or two loops neither drags the swarm back nor makes it oscillate."""
    base = simulate(load_scenario(WORLDS / "nav_planar_5.toml", seed=2))
    late = simulate(
        load_scenario(
            WORLDS / "nav_planar_5.toml", seed=2, overrides=[f"radio.delay.base_s={delay_s}"]
        )
    )
    assert arrival_s(late) <= 1.1 * arrival_s(base)
    assert late.metrics["goal"]["distance_spread_m"] < 1.0
