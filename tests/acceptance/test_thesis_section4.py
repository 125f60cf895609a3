"""Section 4 of the thesis, reproduced: every scenario of worlds/ against what the thesis reports.

Kinematic fidelity over seeds 1-5 (issue 2); multirotor fidelity over seeds 1-3 with the
lattice band widened to 2.80 +- 0.25 m, std <= 0.30 m (issue 3: controller oscillations).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.core.metrics import components, passing_sides
from swarmnet.evaluation import reach_graphs
from swarmnet.sim import SimResult, simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"
SCENARIOS = sorted(p.stem for p in WORLDS.glob("*.toml"))
SEEDS = {"kinematic": (1, 2, 3, 4, 5), "multirotor": (1, 2, 3)}
# (edge mean low, high, edge std max) per fidelity.
LATTICE = {"kinematic": (2.65, 2.95, 0.15), "multirotor": (2.55, 3.05, 0.30)}
FIDELITIES = ("kinematic", "multirotor")


@functools.lru_cache(maxsize=8)
def run(name: str, seed: int, fidelity: str) -> SimResult:
    return simulate(load_scenario(WORLDS / f"{name}.toml", seed=seed, fidelity=fidelity))


def cases() -> list[tuple[str, int, str]]:
    return [(n, s, f) for f in FIDELITIES for n in SCENARIOS for s in SEEDS[f]]


def check_safety(r: SimResult) -> None:
    m = r.metrics
    assert m["collisions"] == 0, f"min pair distance {m['min_pair_distance_m']:.2f} m"
    assert m["obstacle_penetrations"] == 0, f"min obstacle {m['min_obstacle_distance_m']:.2f} m"


def check_boids(r: SimResult, fidelity: str) -> None:
    m = r.metrics
    assert m["order"] >= 0.95
    assert m["mean_speed_mps"] > 0.5, "a Boids swarm keeps flying in a common direction"
    if r.scenario.name == "boids_3d_4":
        lo, hi, std = LATTICE[fidelity]
        assert lo <= m["lattice"]["edge_mean_m"] <= hi
        assert m["lattice"]["edge_std_m"] <= std


def check_two_swarms(r: SimResult) -> None:
    per_loop = [components(reach) for reach in reach_graphs(r.scenario, r.positions)]
    assert set(per_loop) == {2}, "the swarms never hear each other"


def check_split_merge(r: SimResult) -> None:
    """A scheduled partition: two components while it lasts, one swarm after the heal."""
    sc = r.scenario
    (cut, heal) = (e.t_s for e in sc.schedule)
    dt = sc.swarm.loop_period_s
    per_loop = [components(reach) for reach in reach_graphs(r.scenario, r.positions)]
    during = per_loop[round(cut / dt) : round(heal / dt)]
    after = per_loop[round((heal + 5.0) / dt) :]
    assert set(during) == {2}, "the partition cuts the swarm in two although all are in range"
    assert set(after) == {1}, "after the heal the radio-reach graph is connected again"
    a, b = (np.array([sc.uav_ids.index(u) for u in g]) for g in sc.groups)
    gap = np.linalg.norm(r.positions[:, a].mean(axis=1) - r.positions[:, b].mean(axis=1), axis=1)
    assert gap[round(cut / dt) : round(heal / dt)].min() > 8.0, "cut off, the groups stay apart"
    assert gap[round((heal + 10.0) / dt) :].max() < 5.0, "healed, they merge into one swarm"
    assert r.metrics["goal"]["reached_all"]


def check_nav(r: SimResult) -> None:
    goal = r.metrics["goal"]
    assert goal["reached_all"]
    assert goal["distance_spread_m"] < 1.0
    if r.scenario.mode == "planar":
        g = np.asarray(r.scenario.goal.position)
        final = r.positions[-1]
        angles = np.sort(np.degrees(np.arctan2(final[:, 1] - g[1], final[:, 0] - g[0])))
        gaps = np.diff(np.concatenate([angles, [angles[0] + 360.0]]))
        assert np.all(np.abs(gaps - 72.0) <= 10.0), f"pentagon angles {gaps.round(1)}"


def check_gap(r: SimResult) -> None:
    sc = r.scenario
    assert r.metrics["goal"]["reached_all"]
    start = tuple(np.mean(sc.initial_positions, axis=0))
    upper, lower = sorted(sc.obstacles, key=lambda o: -o.y)  # type: ignore[union-attr]
    # Every UAV passes right of the upper tree and left of the lower one: between them.
    n = len(sc.uav_ids)
    assert passing_sides(r.positions, upper, start, sc.goal.position, 100.0) == [-1] * n
    assert passing_sides(r.positions, lower, start, sc.goal.position, 100.0) == [1] * n
    if sc.name == "gap_3d_narrow_5":
        line_x = upper.x  # type: ignore[union-attr]
        stack = 0.0
        for step in r.positions:
            near = step[np.abs(step[:, 0] - line_x) < 3.0]
            if len(near) >= 2:
                stack = max(stack, float(near[:, 2].max() - near[:, 2].min()))
        assert stack >= 1.0, f"vertical stacking while passing {stack:.2f} m"


def check_forest(r: SimResult) -> None:
    sc = r.scenario
    if sc.goal is not None:
        assert r.metrics["goal"]["reached_all"]
        return
    # No goal: the Boids swarm forms and finds its way out of the forest.
    area = sc.raw["forest"]["area"]
    x, y = r.positions[-1].mean(axis=0)[:2]
    assert not (area[0] <= x <= area[2] and area[1] <= y <= area[3]), (x, y)
    assert r.metrics["order"] >= 0.95


@pytest.mark.slow
@pytest.mark.parametrize(("name", "seed", "fidelity"), cases())
def test_scenario_reproduces_section4(name: str, seed: int, fidelity: str) -> None:
    r = run(name, seed, fidelity)
    check_safety(r)
    if name.startswith("boids_"):
        check_boids(r, fidelity)
    elif name == "two_swarms":
        check_two_swarms(r)
    elif name == "split_merge":
        check_split_merge(r)
    elif name.startswith("nav_"):
        check_nav(r)
    elif name.startswith("cylinder_"):
        assert r.metrics["goal"]["reached_all"]
        assert r.metrics["side_split"], "some UAVs pass the tree on each side"
    elif name.startswith("wall_"):
        assert r.metrics["goal"]["reached_all"]
        assert not r.metrics["side_split"], "the swarm goes round the wall on one side"
    elif name.startswith("gap_"):
        check_gap(r)
    elif name.startswith("forest"):
        check_forest(r)
    else:
        pytest.fail(f"worlds/{name}.toml has no Section-4 expectation in this test")


@pytest.mark.parametrize(("seed", "fidelity"), [(s, f) for f in FIDELITIES for s in SEEDS[f]])
def test_bigger_swarm_settles_wider(seed: int, fidelity: str) -> None:
    """Fig. 33/34: with 7 UAVs the separation sums over more neighbours, edges grow."""
    four = run("boids_3d_4", seed, fidelity).metrics["lattice"]["edge_mean_m"]
    seven = run("boids_3d_7", seed, fidelity).metrics["lattice"]["edge_mean_m"]
    assert seven > four


@pytest.mark.parametrize("seed", SEEDS["kinematic"])
def test_each_of_two_swarms_flies_as_if_alone(seed: int) -> None:
    """Fig. 35: out of radio range, each group's trajectory equals the group simulated alone."""
    scenario = load_scenario(WORLDS / "two_swarms.toml", seed=seed)
    together = simulate(scenario)
    for group in scenario.groups:
        alone = simulate(scenario.subset(group))
        columns = [scenario.uav_ids.index(u) for u in group]
        assert np.array_equal(together.positions[:, columns], alone.positions)
        assert np.array_equal(
            together.trajectory.velocities[:, columns], alone.trajectory.velocities
        )


def test_same_seed_same_trajectory_other_seed_differs() -> None:
    a = simulate(load_scenario(WORLDS / "cylinder_3d_5.toml", seed=3, duration_s=20))
    b = simulate(load_scenario(WORLDS / "cylinder_3d_5.toml", seed=3, duration_s=20))
    c = simulate(load_scenario(WORLDS / "cylinder_3d_5.toml", seed=4, duration_s=20))
    assert a.metrics["trajectory_sha256"] == b.metrics["trajectory_sha256"]
    assert a.metrics["trajectory_sha256"] != c.metrics["trajectory_sha256"]
    assert np.isfinite(a.positions).all()
