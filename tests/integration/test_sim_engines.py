"""The batch engine of ``swarm sim`` flies the reference engine's run, bit for bit.

Same ``trajectory_sha256`` and every other ``metrics.json`` number (radio counters included),
the same events in the same order, and the same recording, on every world, in both
fidelities, and through radios that delay, reorder, duplicate, queue and drop. Runs are
shortened to keep the suite quick; the kinematic ones still cover the worlds' interesting
part (obstacles, splits, the radio schedule of ``split_merge``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder, read_run
from swarmnet.scenario import Scenario
from swarmnet.sim import ENGINES, SimResult, simulate

ROOT = Path(__file__).resolve().parents[2]
WORLDS = sorted(p.stem for p in (ROOT / "worlds").glob("*.toml"))


def both(scenario: Scenario) -> tuple[SimResult, SimResult]:
    return simulate(scenario, engine="reference"), simulate(scenario, engine="batch")


def assert_same(ref: SimResult, batch: SimResult) -> None:
    assert batch.metrics["trajectory_sha256"] == ref.metrics["trajectory_sha256"]
    assert batch.metrics == ref.metrics
    assert batch.events == ref.events
    np.testing.assert_array_equal(
        batch.trajectory.neighbour_counts, ref.trajectory.neighbour_counts
    )
    np.testing.assert_array_equal(
        batch.trajectory.obstacle_distance, ref.trajectory.obstacle_distance
    )


@pytest.mark.parametrize("world", WORLDS)
def test_kinematic_runs_are_the_same(world: str) -> None:
    scenario = load_scenario(ROOT / "worlds" / f"{world}.toml")
    if scenario.duration_s > 30.0:
        scenario = load_scenario(ROOT / "worlds" / f"{world}.toml", duration_s=30.0)
    assert_same(*both(scenario))


@pytest.mark.parametrize("world", WORLDS)
def test_multirotor_runs_are_the_same(world: str) -> None:
    path = ROOT / "worlds" / f"{world}.toml"
    assert_same(*both(load_scenario(path, fidelity="multirotor", duration_s=1.5)))


RADIOS: dict[str, tuple[str, list[str], float]] = {
    # The main job's channel (scripts/main.sh): short range, ramp loss, bursts, jitter.
    "main_job": ("forest9_3d", [], 25.0),
    "late_jittered_duplicated_fifo": (
        "nav_3d_5",
        [
            "radio.delay.base_s=0.15",
            'radio.delay.jitter="normal"',
            "radio.delay.jitter_s=0.08",
            "radio.delay.fifo=true",
            "radio.duplicate_p=0.3",
            "radio.loss.iid_p=0.2",
        ],
        12.0,
    ),
    "reordering_uniform_jitter": (
        "boids_3d_7",
        [
            "radio.delay.base_s=0.05",
            'radio.delay.jitter="uniform"',
            "radio.delay.jitter_s=0.2",
            "radio.duplicate_p=0.2",
        ],
        12.0,
    ),  # fmt: skip
    "queued_logdistance": (
        "wall_3d_6",
        [
            'radio.model="logdistance"',
            "radio.queue.bitrate_bps=12000",
            "radio.queue.capacity=2",
            "radio.delay.base_s=0.02",
        ],
        12.0,
    ),  # fmt: skip
    # Long delays: entries arrive stale and time out (lost, then joined again).
    "stale_and_timed_out": (
        "nav_planar_5",
        ["radio.delay.base_s=0.9", "radio.loss.iid_p=0.6"],
        15.0,
    ),
}


def _main_job_channel() -> list[str]:
    import re

    text = (ROOT / "scripts" / "main.sh").read_text(encoding="utf-8")
    return re.findall(r"--set '([^']+)'", text)


@pytest.mark.parametrize("name", sorted(RADIOS))
def test_runs_through_imperfect_radios_are_the_same(name: str) -> None:
    world, overrides, duration = RADIOS[name]
    if name == "main_job":
        overrides = _main_job_channel()
    scenario = load_scenario(
        ROOT / "worlds" / f"{world}.toml", overrides=overrides, duration_s=duration
    )
    ref, batch = both(scenario)
    assert_same(ref, batch)
    radio = ref.metrics["radio"]
    # The channel did drop or duplicate, so the engines had something to get wrong.
    assert radio["delivered"] < radio["sent"] or radio["duplicated"] > 0


def test_a_straggler_world_is_the_same() -> None:
    """Issue 12's world: 12 UAVs, a straggler at a tree; the stalled tracking decides."""
    scenario = load_scenario(
        ROOT / "worlds" / "forest9_3d.toml",
        uavs=12,
        overrides=["forest.layout_seed=23", "groups.0.spread_m=7"],
        duration_s=60.0,
    )
    assert_same(*both(scenario))


def test_the_recordings_are_the_same(tmp_path: Path) -> None:
    """``run.mcap`` byte for byte: states, neighbours, whom each UAV heard, the radio graph,
    events and radio counters (a ``swarm sim`` recording holds no wall-clock time)."""
    scenario = load_scenario(
        ROOT / "worlds" / "nav_3d_5.toml",
        duration_s=6.0,
        overrides=["radio.loss.iid_p=0.3", "radio.delay.base_s=0.2", "radio.duplicate_p=0.2"],
    )
    results = {}
    for engine in ENGINES:
        with RunRecorder(tmp_path / f"{engine}.mcap", scenario.meta()) as recorder:
            results[engine] = simulate(scenario, recorder=recorder, engine=engine)
    assert results["batch"].events == results["reference"].events
    assert all(e["recorded"] for e in results["batch"].events)
    batch, ref = read_run(tmp_path / "batch.mcap"), read_run(tmp_path / "reference.mcap")
    assert batch.heard == ref.heard and batch.neighbours == ref.neighbours
    assert (tmp_path / "batch.mcap").read_bytes() == (tmp_path / "reference.mcap").read_bytes()


def test_an_unknown_engine_is_refused() -> None:
    scenario = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", duration_s=0.2)
    with pytest.raises(ValueError, match="engine"):
        simulate(scenario, engine="warp")


def test_a_large_swarm_is_the_same() -> None:
    """150 UAVs: the radio's sparse decisions (range grid, ``sim.sparse_decide``) and tables
    whose pairs come and go at the range's edge."""
    scenario = load_scenario(
        ROOT / "worlds" / "nav_3d_5.toml",
        uavs=150,
        duration_s=1.5,
        overrides=[
            "groups.0.spread_m=28",
            'radio.model="ramp"',
            "radio.range_m=12",
            "radio.loss.ramp_start_m=4",
            "radio.loss.edge_p=0.5",
            "radio.burst.bad_fraction=0.05",
            "radio.duplicate_p=0.1",
        ],
    )
    ref, batch = both(scenario)
    assert_same(ref, batch)
    assert any(e["kind"] == "lost" for e in ref.events)


def test_the_events_without_a_recorder_are_those_of_a_recorded_run(tmp_path: Path) -> None:
    """Without a recorder the batch engine makes its joined/lost events only when read
    (``sim.neighbour_events``): the same list, in the same order among the radio's events."""
    # A partition and its heal, and links at the ramp's edge that come and go.
    ramp = ['radio.model="ramp"', "radio.range_m=12", "radio.loss.ramp_start_m=4"]
    scenario = load_scenario(
        ROOT / "worlds" / "split_merge.toml",
        duration_s=30.0,
        overrides=[*ramp, "radio.loss.edge_p=0.5", "radio.burst.bad_fraction=0.05"],
    )
    with RunRecorder(tmp_path / "run.mcap", scenario.meta()) as recorder:
        recorded = simulate(scenario, recorder=recorder, engine="batch").events
    plain = simulate(scenario, engine="batch").events
    assert {e["kind"] for e in plain} >= {"joined", "lost", "radio"}
    assert plain == [{k: v for k, v in e.items() if k != "recorded"} for e in recorded]
