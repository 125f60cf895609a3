"""Batched obstacle distances: FCL's floats, bit for bit, with the closed forms as the filter."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmnet.config import load_scenario
from swarmnet.core.batch_distance import (
    SMALL_N,
    NearGrid,
    nearest_distance_batch,
    nearest_floor_batch,
)
from swarmnet.core.geometry import ObstacleField, contains
from swarmnet.core.obstacle_arrays import aabb, surface_hits
from swarmnet.core.obstacle_hits import FCL_SLACK_M, FCL_SLACK_REL, estimate
from swarmnet.core.types import Box, Cylinder

WORLDS = sorted(Path(__file__).resolve().parents[2].joinpath("worlds").glob("*.toml"))
WITH_OBSTACLES = [w for w in WORLDS if load_scenario(w).obstacles]

coord = st.floats(-25, 25, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, st.floats(-5, 25, allow_nan=False))
cylinder = st.builds(
    Cylinder, coord, coord, st.floats(0.1, 3.0), st.floats(-2.0, 2.0), st.floats(3.0, 20.0)
)
box = st.builds(
    Box,
    st.tuples(coord, coord, st.floats(0, 10)),
    st.tuples(st.floats(0.2, 12.0), st.floats(0.2, 12.0), st.floats(0.5, 15.0)),
)


def scalar(field: ObstacleField, points: np.ndarray, max_range: float) -> list[float]:
    """``nearest_distance`` point by point (NaN rows: inf, as the safety check skips them)."""
    return [
        math.inf if math.isnan(p[0]) else field.nearest_distance((p[0], p[1], p[2]), max_range)
        for p in points.tolist()
    ]


def around(field: ObstacleField, count: int, seed: int) -> np.ndarray:
    """Random points over the obstacles' bounding box grown by 12 m, some of them NaN."""
    lo = np.min([aabb(o)[0] for o in field.obstacles], axis=0) - 12.0
    hi = np.max([aabb(o)[1] for o in field.obstacles], axis=0) + 12.0
    points = lo + np.random.default_rng(seed).random((count, 3)) * (hi - lo)
    points[::37] = np.nan
    return points


@pytest.mark.parametrize("world", WITH_OBSTACLES, ids=lambda w: w.stem)
def test_fcl_never_measures_much_shorter_than_the_closed_form(world: Path) -> None:
    """The bound the batch relies on, on every world's obstacles: FCL is at least the closed
    form less a tenth of the slack ``fcl_floor`` takes off (it is often longer)."""
    closed = ObstacleField(load_scenario(world).obstacles, closed_form=True)
    points = around(closed, 150, 3)
    points = points[np.isfinite(points).all(axis=1)]
    worst = math.inf
    for p in points.tolist():
        q = (p[0], p[1], p[2])
        for k in range(len(closed)):
            exact = closed.query(k, q).distance
            if exact > 15.0:
                continue
            margin = closed.distance_fcl(k, q) - exact
            worst = min(worst, margin + 0.1 * (FCL_SLACK_M + FCL_SLACK_REL * abs(exact)))
            assert closed.distance_fcl(k, q) == closed.query_fcl(k, q).distance
    assert worst >= 0.0
    # The batch filters with ``estimate``: the closed form to rounding.
    rows = np.repeat(np.arange(len(points)), len(closed))
    index = np.tile(np.arange(len(closed)), len(points))
    exact, _ = surface_hits(closed.arrays, points[rows], index)
    assert np.allclose(estimate(closed.arrays, points[rows], index), exact, rtol=0, atol=1e-9)


@pytest.mark.parametrize("world", WITH_OBSTACLES, ids=lambda w: w.stem)
@pytest.mark.parametrize("closed_form", [False, True])
def test_batch_is_nearest_distance_on_every_world(world: Path, closed_form: bool) -> None:
    field = ObstacleField(load_scenario(world).obstacles, closed_form=closed_form)
    points = around(field, 400, 5)
    for max_range in (10.0, 2.5, 7.0):
        got = nearest_distance_batch(field, points, max_range)
        assert got.tolist() == scalar(field, points, max_range)


@settings(max_examples=120, deadline=None)
@given(
    st.lists(st.one_of(cylinder, box), min_size=1, max_size=12),
    st.lists(point, min_size=SMALL_N + 1, max_size=40),
    st.floats(0.5, 15.0),
    st.floats(2.0, 8.0),
)
def test_batch_is_nearest_distance_on_random_fields(obs, points, max_range, cell) -> None:  # type: ignore[no-untyped-def]
    """More points than ``SMALL_N``, so the array path runs (below it, the scalar one).

    Outside every obstacle: inside, FCL's EPA does not repeat itself on degenerate points (on
    a cylinder's axis it gave another depth from call to call, before that zone went to the
    closed form, ``geometry.near_axis``), so no two runs agreed there.
    """
    assume(not any(contains(o, q) for o in obs for q in points))
    field = ObstacleField(tuple(obs), cell_m=cell)
    p = np.array(points, dtype=float)
    assert nearest_distance_batch(field, p, max_range).tolist() == scalar(field, p, max_range)


@settings(max_examples=120, deadline=None)
@given(
    st.lists(st.one_of(cylinder, box), min_size=1, max_size=12),
    st.integers(0, 2**32 - 1),
    st.floats(0.5, 15.0),
    st.booleans(),
)
def test_the_floor_is_never_above_the_distance(obs, seed, max_range, closed_form) -> None:  # type: ignore[no-untyped-def]
    """``nearest_floor_batch`` bounds ``nearest_distance_batch`` from below on every row (so
    the evaluator may rule UAV-loops out of the minimum by it); on a closed-form field it
    is the distance itself."""
    field = ObstacleField(tuple(obs), closed_form=closed_form)
    rng = np.random.default_rng(seed)
    probes = around(field, 60, seed % 1000)
    surface = [
        field.query_fcl(int(rng.integers(len(obs))), (q[0], q[1], q[2])).point
        for q in probes[np.isfinite(probes).all(axis=1)].tolist()
    ]
    points = np.concatenate([np.array(surface) + rng.normal(0.0, 0.5, (len(surface), 3)), probes])
    outside = [not any(contains(o, q) for o in obs) for q in points.tolist()]
    points = points[np.array(outside)]  # inside, FCL's depth is not repeatable (see above)
    floor = nearest_floor_batch(field, points, max_range)
    exact = nearest_distance_batch(field, points, max_range)
    assert (floor <= exact).all()
    assert np.isinf(floor[np.isnan(points).any(axis=1)]).all()
    if closed_form:  # the closed forms are the numbers themselves: the bound is reached
        finite = np.isfinite(exact)
        assert (floor[finite] == exact[finite]).all()


def test_unbounded_and_empty_queries() -> None:
    field = ObstacleField((Cylinder(0.0, 0.0, 1.0, 0.0, 10.0),))
    far = np.array([[300.0, 0.0, 5.0], [np.nan, 0.0, 0.0]])
    assert nearest_distance_batch(field, far, math.inf).tolist() == [
        field.nearest_distance((300.0, 0.0, 5.0)),
        math.inf,
    ]
    assert nearest_distance_batch(field, far, 10.0).tolist() == [math.inf, math.inf]
    assert nearest_distance_batch(ObstacleField(()), far, 10.0).tolist() == [math.inf] * 2
    assert nearest_floor_batch(field, far, math.inf).tolist() == [-math.inf, math.inf]
    assert nearest_floor_batch(field, far, 10.0).tolist() == [math.inf, math.inf]


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.one_of(cylinder, box), min_size=1, max_size=12),
    st.integers(0, 2**32 - 1),
    st.floats(0.05, 1.5),
)
def test_the_near_grid_clears_only_points_farther_than_its_distance(obs, seed, distance) -> None:  # type: ignore[no-untyped-def]
    """Every point with FCL's distance below ``distance`` is near (points on and around the
    surfaces, where it matters); most points some metres off are cleared."""
    field = ObstacleField(tuple(obs))
    rng = np.random.default_rng(seed)
    # Points on the surfaces (FCL's nearest points of random probes) moved a little.
    probes = around(field, 60, seed % 1000)
    probes = probes[np.isfinite(probes).all(axis=1)]
    surface = []
    for q in probes.tolist():
        k = int(rng.integers(len(obs)))
        surface.append(field.query_fcl(k, (q[0], q[1], q[2])).point)
    points = np.array(surface) + rng.normal(0.0, distance, (len(surface), 3))
    points = np.concatenate([points, probes, np.full((2, 3), np.nan)])
    grid = NearGrid(field, distance)
    near = set(grid.rows(points).tolist())
    # A few points go one by one in plain floats: the same rows as the array steps.
    odd = np.concatenate([points, [[np.inf, 0.0, 0.0], [0.0, -np.inf, 1.0], [1e300, 0.0, 0.0]]])
    assert len(odd) > SMALL_N
    assert grid._rows_one_by_one(odd).tolist() == grid.rows(odd).tolist()
    assert set(grid.rows(points[:SMALL_N]).tolist()) == {i for i in near if i < SMALL_N}
    for i, p in enumerate(points.tolist()):
        if math.isnan(p[0]):
            assert i not in near
        elif field.nearest_distance((p[0], p[1], p[2]), 10.0) < distance:
            assert i in near
    far = [i for i, p in enumerate(probes.tolist())
           if field.nearest_distance((p[0], p[1], p[2]), 10.0) > distance + 3.0]  # fmt: skip
    cleared = [i for i in far if i + len(surface) not in near]
    assert len(cleared) >= 0.5 * len(far)
