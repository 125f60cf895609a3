"""The streaming evaluator gives ``compute_metrics``' numbers, bit for bit, on every world.

``swarm sim`` evaluates loop by loop (``swarmnet.evaluator.Evaluator``); the reference is the
dense evaluation of the whole trajectory (every pair's distance over the run, the (T, N, N)
reach graphs). Also: missing samples, a radio schedule, the recorder's subsets of UAVs, and
the edge-list reductions above ``DENSE_LIMIT`` against the dense ones.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.core import graph_metrics as g
from swarmnet.core import metrics as m
from swarmnet.core.pairs import close_pairs, min_pair_distance
from swarmnet.evaluation import compute_metrics, obstacle_distances, reach_graphs
from swarmnet.evaluator import DENSE_LIMIT, Evaluator
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"


def reference(scenario, positions, velocities, counts):  # type: ignore[no-untyped-def]
    """Today's dense evaluation of a whole trajectory."""
    distance, check = obstacle_distances(scenario, positions)
    reach = reach_graphs(scenario, positions)
    trajectory = m.Trajectory(positions, velocities, distance, counts, reach)
    return compute_metrics(scenario, trajectory, len(check.penetrating))


def streamed(scenario, positions, velocities, counts):  # type: ignore[no-untyped-def]
    ev = Evaluator(scenario)
    dt = scenario.swarm.loop_period_s
    for k in range(len(positions)):
        ev.loop(k, (k + 1) * dt, scenario.uav_ids, positions[k], velocities[k], counts[k])
    return ev.finish()


def same(a: dict, b: dict) -> None:  # type: ignore[type-arg]
    # JSON text: NaN == NaN, and every float to its last bit (repr round-trips).
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


FULL_LENGTH = {"forest9_3d", "split_merge", "two_swarms"}
"""Flown to their end; the rest for their first ``SHORT_S`` (the test's time stays short)."""
SHORT_S = 15.0


@pytest.mark.parametrize("world", sorted(p.stem for p in WORLDS.glob("*.toml")))
def test_sim_metrics_equal_the_dense_evaluation_on_every_world(world: str) -> None:
    sc = load_scenario(WORLDS / f"{world}.toml", seed=2)
    if world not in FULL_LENGTH:
        sc = replace(sc, duration_s=min(sc.duration_s, SHORT_S))
    r = simulate(sc)
    flown = r.trajectory
    want = reference(r.scenario, flown.positions, flown.velocities, flown.neighbour_counts)
    got = dict(r.metrics)
    got["radio"] = None
    same(got, want)
    assert r.trajectory.reach is None


def test_missing_samples_and_a_schedule_evaluate_alike() -> None:
    sc = load_scenario(WORLDS / "split_merge.toml", seed=1)
    r = simulate(replace(sc, duration_s=30.0))
    p, v = r.positions.copy(), r.trajectory.velocities.copy()
    rng = np.random.default_rng(7)
    gone = rng.random(p.shape[:2]) < 0.2
    p[gone], v[gone] = np.nan, np.nan
    p[-5:, 0] = np.nan  # a UAV that died before the end
    counts = r.trajectory.neighbour_counts
    same(streamed(r.scenario, p, v, counts), reference(r.scenario, p, v, counts))


def test_a_subset_of_uavs_per_loop_is_the_rest_missing() -> None:
    sc = replace(load_scenario(WORLDS / "forest9_3d.toml", seed=1), duration_s=4.0)
    r = simulate(sc)
    p, v = r.positions.copy(), r.trajectory.velocities.copy()
    counts = r.trajectory.neighbour_counts
    ev = Evaluator(sc)
    dt = sc.swarm.loop_period_s
    for k in range(sc.loops):
        keep = [i for i in range(len(sc.uav_ids)) if (i + k) % 3]
        ids = [sc.uav_ids[i] for i in keep][::-1]
        ev.loop(k, (k + 1) * dt, ids, p[k, keep][::-1], v[k, keep][::-1], counts[k, keep][::-1])
        drop = [i for i in range(len(sc.uav_ids)) if not (i + k) % 3]
        p[k, drop], v[k, drop] = np.nan, np.nan
    same(ev.finish(), reference(sc, p, v, counts))


def test_loops_come_in_order_and_all_of_them_before_finish() -> None:
    sc = replace(load_scenario(WORLDS / "nav_3d_5.toml", seed=1), duration_s=1.0)
    ev = Evaluator(sc)
    row = np.array(sc.initial_positions, dtype=float)
    ev.loop(2, 0.3, sc.uav_ids, row, row * 0, [0] * len(row))
    with pytest.raises(ValueError, match="out of order"):
        ev.loop(1, 0.2, sc.uav_ids, row, row * 0, [0] * len(row))
    with pytest.raises(ValueError, match="loops evaluated"):
        ev.finish()


def test_close_pairs_are_every_pair_closer_than_h_in_combinations_order() -> None:
    rng = np.random.default_rng(3)
    for n, h in ((2, 1.0), (40, 3.0), (300, 2.5), (300, 80.0)):
        p = rng.uniform(-20, 20, (n, 3))
        p[rng.random(n) < 0.1] = np.nan
        p[n // 2 :: 7] = p[n // 2]  # coincident UAVs (distance 0)
        p[-1] = (1e9, 0.0, 0.0)  # a diverged one
        i, j, d = close_pairs(p, h)
        dense = m.pair_distances(p[None])[0]
        ii, jj = np.triu_indices(n, 1)
        want = np.isfinite(dense) & (dense < h)
        assert np.array_equal(ii[want], i) and np.array_equal(jj[want], j)
        assert np.array_equal(dense[want], d)
        assert min_pair_distance(p, h) == np.nanmin(dense)
    far = np.array([[0.0, 0.0, 0.0], [1e9, 0.0, 0.0], [1e9, 5.0, 0.0]])
    assert min_pair_distance(far, 1.0) == 5.0
    assert math.isnan(min_pair_distance(np.full((3, 3), np.nan), 1.0))


def test_edge_list_reductions_match_the_dense_ones() -> None:
    rng = np.random.default_rng(5)
    for n, radius in ((DENSE_LIMIT + 44, 30.0), (60, 12.0), (80, 9.0)):
        p = rng.uniform(0, 100, (n, 3)) * (1, 1, 0.2)
        v = rng.normal(size=(n, 3))
        v[:3] = 0.0  # still UAVs have no direction
        i, j, _ = close_pairs(p, radius)
        reach = np.zeros((n, n), dtype=bool)
        reach[i, j] = reach[j, i] = True
        assert g.components(n, i, j) == m.components(reach)
        assert g.order(v, i, j) == pytest.approx(m.order(v, reach), rel=1e-12)
        value, _ = g.connectivity(n, i, j)
        assert value == pytest.approx(m.connectivity(reach), rel=1e-8, abs=1e-15)


@pytest.mark.parametrize("pairs_up_to", [1024, 0])
def test_reach_edges_by_grid_by_pairs_and_by_blocks_are_reach_matrix(
    monkeypatch, pairs_up_to: int
) -> None:  # type: ignore[no-untyped-def]
    import swarmnet.reach_edges as module
    from swarmnet.evaluator import reach_edges
    from swarmnet.radio.channel import RadioChannel
    from swarmnet.radio.reach import reach_matrix

    monkeypatch.setattr(module, "_PAIRS_UP_TO", pairs_up_to)
    sc = load_scenario(WORLDS / "nav_3d_5.toml", seed=1)
    rng = np.random.default_rng(11)
    for width in (60.0, 2000.0):  # all pairs or blocks (range covers much), grid (short)
        p = rng.uniform(0, width, (DENSE_LIMIT + 40, 3)) * (1, 1, 0.01)
        p[:5] = np.nan
        ids = list(range(len(p)))
        channel = RadioChannel(sc.radio, 1)
        want = np.argwhere(np.triu(reach_matrix(channel, p, ids), k=1))
        i, j = reach_edges(channel, p, ids)
        assert np.array_equal(np.stack([i, j], axis=1), want)
        # With link faults: a partition and a blacked-out UAV.
        channel.partition([ids[::2], ids[1::2]])
        channel.blackout(ids[7])
        want = np.argwhere(np.triu(reach_matrix(channel, p, ids), k=1))
        assert len(want)
        i, j = reach_edges(channel, p, ids)
        assert np.array_equal(np.stack([i, j], axis=1), want)


@pytest.mark.parametrize("block", [None, 50])
def test_streamed_obstacle_distances_are_the_safety_checks(monkeypatch, block) -> None:  # type: ignore[no-untyped-def]
    """Measured in batches of loops (``_measure``; here also in blocks of 50 UAV-loops), the
    (T, N) distances are ``SafetyCheck.loop``'s, loop by loop, bit for bit."""
    import swarmnet.evaluator as evaluator

    if block is not None:
        monkeypatch.setattr(evaluator, "_DISTANCE_ROWS", block)
    sc = replace(load_scenario(WORLDS / "forest9_3d.toml", seed=1), duration_s=30.0)
    r = simulate(sc)
    p, v = r.positions.copy(), r.trajectory.velocities.copy()
    p[::7, 3] = np.nan
    want, _ = obstacle_distances(sc, p)
    assert np.isfinite(want).sum() > 100  # near the trees
    ev = Evaluator(sc)
    dt = sc.swarm.loop_period_s
    for k in range(sc.loops):
        ev.loop(k, (k + 1) * dt, sc.uav_ids, p[k], v[k], r.trajectory.neighbour_counts[k])
        if k == 40:
            assert ev.trajectory.obstacle_distance.tobytes() == want[:41].tobytes()
    ev.finish()
    assert ev.trajectory.obstacle_distance.tobytes() == want.tobytes()


def test_events_alone_are_the_loops_events() -> None:
    """``SafetyCheck.events`` (distances only where the near grid cannot clear a UAV) finds
    the penetrations and collisions ``SafetyCheck.loop`` finds, in its order."""
    from swarmnet.evaluation import SafetyCheck

    sc = load_scenario(WORLDS / "forest9_3d.toml", seed=1)
    trees = [o for o in sc.obstacles if hasattr(o, "radius")][:6]
    rng = np.random.default_rng(4)
    n, loops = 12, 60
    # UAVs flying straight through trees' trunks (and some pairs through each other).
    start = np.array([[t.x - 3.0, t.y + rng.uniform(-0.6, 0.6), 5.0] for t in trees] * 2)[:n]
    start[6:] += (0.0, 0.05, 0.0)
    step = np.array([0.1, 0.0, 0.0])
    ids = tuple(range(1, n + 1))
    check_loop, check_events = SafetyCheck(sc), SafetyCheck(sc)
    found = 0
    for k in range(loops):
        row = start + k * step
        row[k % n] = np.nan
        _, want = check_loop.loop(k * 0.1, ids, row)
        got = check_events.events(k * 0.1, ids, row)
        assert got == want
        found += len(want)
    assert check_loop.penetrating == check_events.penetrating and check_loop.penetrating
    assert check_loop.collided == check_events.collided and check_loop.collided
    assert found


def test_order_grouped_is_order_bit_for_bit() -> None:
    rng = np.random.default_rng(8)
    for _ in range(150):
        n = int(rng.integers(1, 160))
        v = rng.normal(size=(n, 3))
        v[rng.random(n) < 0.1] = 0.0  # still UAVs have no direction
        reach = rng.random((n, n)) < rng.random()
        reach |= reach.T
        want, got = m.order(v, reach), m.order_grouped(v, reach)
        assert (want is None and got is None) or np.float64(want).tobytes() == np.float64(
            got
        ).tobytes()


def test_the_minimum_obstacle_distance_is_found_from_few_uav_loops(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """``finish`` gives the least of the (T, N) distances ``SafetyCheck.loop`` measures, while
    measuring only the UAV-loops the closed-form floor cannot rule out; the distances
    themselves are measured when the trajectory's are read."""
    import swarmnet.evaluator as evaluator

    measured = []
    original = evaluator.nearest_distance_batch

    def counting(field, positions, max_range):  # type: ignore[no-untyped-def]
        measured.append(len(positions))
        return original(field, positions, max_range)

    monkeypatch.setattr(evaluator, "nearest_distance_batch", counting)
    sc = replace(load_scenario(WORLDS / "forest9_3d.toml", seed=1), duration_s=30.0)
    r = simulate(sc)
    p, v = r.positions.copy(), r.trajectory.velocities.copy()
    want, _ = obstacle_distances(sc, p)
    finite = want[np.isfinite(want)]
    assert finite.size > 1000
    ev = Evaluator(sc)
    dt = sc.swarm.loop_period_s
    for k in range(sc.loops):
        ev.loop(k, (k + 1) * dt, sc.uav_ids, p[k], v[k], r.trajectory.neighbour_counts[k])
    measured.clear()
    got = ev.finish()["min_obstacle_distance_m"]
    assert got == float(finite.min())
    assert 0 < sum(measured) < 0.05 * finite.size
    assert ev.trajectory.obstacle_distance.tobytes() == want.tobytes()


def test_edge_list_order_and_components_keep_their_numbers() -> None:
    """``graph_metrics.order`` from contiguous columns is the row-wise sum's number bit for
    bit (some UAVs still, and all moving); ``components`` the same from edges in any order."""
    rng = np.random.default_rng(8)
    n = 600
    p = rng.uniform(0, 100, (n, 3)) * (1, 1, 0.2)
    i, j, _ = close_pairs(p, 12.0)
    assert len(i) > 5000
    for still in (0, 5):
        v = rng.normal(size=(n, 3))
        v[:still] = 0.0
        speed = np.linalg.norm(v, axis=1)
        moving = speed > 1e-3
        unit = np.where(moving[:, None], v / np.maximum(speed, 1e-3)[:, None], 0.0)
        both = moving[i] & moving[j]
        a, b = i[both], j[both]
        cos = np.sum(unit[a] * unit[b], axis=1)
        total = np.bincount(a, cos, n) + np.bincount(b, cos, n)
        count = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
        assert g.order(v, i, j) == float(np.mean(total[count > 0] / count[count > 0]))
    i, j, _ = close_pairs(p, 5.0)
    reach = np.zeros((n, n), dtype=bool)
    reach[i, j] = reach[j, i] = True
    shuffled = rng.permutation(len(i))
    assert g.components(n, i[shuffled], j[shuffled]) == g.components(n, i, j) > 1
    assert g.components(n, i, j) == m.components(reach)


def test_reach_candidates_kept_from_loop_to_loop_give_the_grids_edges() -> None:
    """A swarm many ranges wide moving loop by loop (slowly, then a jump; a UAV losing its
    sample and coming back; the range changed): the kept candidates give exactly the edges
    of a fresh grid search, and spare most searches while the UAVs move little."""
    from swarmnet.evaluator import reach_edges
    from swarmnet.radio.channel import RadioChannel
    from swarmnet.reach_edges import ReachCandidates

    sc = load_scenario(WORLDS / "nav_3d_5.toml", seed=1)
    channel = RadioChannel(sc.radio, 1)
    rng = np.random.default_rng(4)
    n = DENSE_LIMIT + 200
    p = rng.uniform(0, 12 * sc.radio.range_m, (n, 3)) * (1, 1, 0.01)
    v = rng.normal(0.0, 0.005 * sc.radio.range_m, (n, 3))
    ids = list(range(n))
    kept = ReachCandidates()
    for k in range(40):
        p = p + v
        q = p.copy()
        if k == 20:
            q += rng.normal(0.0, sc.radio.range_m, (n, 3))  # a jump: a new search
        if 10 <= k < 14:
            q[3] = np.nan
        if k == 30:
            channel.update(range_m=channel.params.range_m * 0.7)
        want = reach_edges(channel, q, ids)
        got = reach_edges(channel, q, ids, kept)
        assert len(want[0]) > 100
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert 4 <= kept.searches <= 20


def test_the_laplacian_is_scipys_canonical_csr() -> None:
    """``graph_metrics._laplacian`` holds the very arrays scipy's COO -> CSR gives (so
    lambda_2's products are the same floats), from sorted and from shuffled edges."""
    import scipy.sparse as sp

    from swarmnet.core.graph_metrics import _laplacian

    rng = np.random.default_rng(9)
    # The last two are packed swarms (a gathered flock: most pairs linked), built through
    # the (N, N) mask (graph_metrics._laplacian_dense); the first two by the sort.
    for n, radius, box in ((300, 15.0, 100.0), (700, 30.0, 100.0), (400, 20.0, 30.0),
                           (90, 40.0, 30.0)):  # fmt: skip
        p = rng.uniform(0, box, (n, 3)) * (1, 1, 0.2)
        i, j, _ = close_pairs(p, radius)
        degree = (np.bincount(i, minlength=n) + np.bincount(j, minlength=n)).astype(float)
        d = np.arange(n)
        want = sp.csr_array(
            (
                np.concatenate([np.full(2 * len(i), -1.0), degree]),
                (np.concatenate([i, j, d]), np.concatenate([j, i, d])),
            ),
            shape=(n, n),
        )
        shuffled = rng.permutation(len(i))
        for a, b in ((i, j), (i[shuffled], j[shuffled])):
            got = _laplacian(n, a, b, degree)
            assert np.array_equal(got.indptr, want.indptr)
            assert np.array_equal(got.indices, want.indices)
            assert got.data.tobytes() == want.data.tobytes()
            # Contiguous arrays: scipy would copy strided ones in every product.
            assert got.indices.flags["C_CONTIGUOUS"] and got.data.flags["C_CONTIGUOUS"]
