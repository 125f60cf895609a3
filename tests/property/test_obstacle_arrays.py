"""Closed-form obstacle distances: close to FCL, and the same floats for one UAV and for N."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmnet.core.batch_obstacle import ray_blocked_batch
from swarmnet.core.geometry import ObstacleField, contains, ray_blocked
from swarmnet.core.obstacle_arrays import ObstacleArrays, aabb
from swarmnet.core.obstacle_hits import within_batch
from swarmnet.core.types import Box, Cylinder, Obstacle

coord = st.floats(-25, 25, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, st.floats(-5, 25, allow_nan=False))
cylinder = st.builds(
    Cylinder,
    coord,
    coord,
    st.floats(0.1, 3.0),
    st.floats(-2.0, 2.0),
    st.floats(3.0, 20.0),
)
box = st.builds(
    Box,
    st.tuples(coord, coord, st.floats(0, 10)),
    st.tuples(st.floats(0.2, 12.0), st.floats(0.2, 12.0), st.floats(0.5, 15.0)),
)
obstacles = st.lists(st.one_of(cylinder, box), min_size=1, max_size=12)


def fcl_tolerance(distance: float) -> float:
    """FCL's GJK stops short of the exact distance: about 1e-4 relative on round shapes
    (measured: 2 mm at 30 m from a tree), exact on boxes."""
    return 1e-3 + 1e-4 * abs(distance)


@settings(max_examples=150, deadline=None)
@given(st.one_of(cylinder, box), point)
def test_closed_form_agrees_with_fcl(obstacle: Obstacle, p) -> None:  # type: ignore[no-untyped-def]
    check_against_fcl(obstacle, p)


def check_against_fcl(obstacle: Obstacle, p: tuple[float, float, float]) -> None:
    """The closed form's distance, nearest point and normal against FCL's at point p."""
    field = ObstacleField((obstacle,), closed_form=True)
    mine, ref = field.query(0, p), field.query_fcl(0, p)
    tol = fcl_tolerance(ref.distance)
    assert math.isclose(math.sqrt(sum(c * c for c in mine.normal)), 1.0, abs_tol=1e-12)
    # The nearest point is on the surface and realizes the distance.
    q = mine.point
    assert contains(obstacle, q, 1e-9) and not contains(obstacle, q, -1e-9)
    assert math.isclose(math.dist(p, q), abs(mine.distance), abs_tol=1e-9)
    if mine.distance > 0.0:
        # Outside by the closed form's own sign: never nearer than the AABB (a lower bound).
        # FCL's sign is no guide within its tolerance of the surface: 1.2e-7 m inside a
        # cylinder it measures +6e-7 m (test_fcl_calls_a_point_just_inside_a_cylinder_outside).
        lo, hi = aabb(obstacle)
        gap = [max(lo[k] - p[k], 0.0, p[k] - hi[k]) for k in range(3)]
        assert mine.distance >= math.sqrt(sum(g * g for g in gap)) - 1e-12
    if ref.distance > 0.0:
        # Outside by FCL: never farther than FCL.
        assert mine.distance <= ref.distance + tol
        if math.isclose(mine.distance, ref.distance, abs_tol=tol) and ref.distance > 0.05:
            # FCL's witness point may sit a distance s along the surface from the nearest
            # point; that makes its distance longer by about s^2 / 2d (less on a convex
            # surface) and turns its normal by about s / d, so by up to sqrt(2 * excess / d).
            # Level with a cylinder's rim its witness is off by 0.0125 m at d = 0.12 m
            # (test_fcl_turns_the_normal_level_with_a_rim); elsewhere it is within 0.05.
            excess = max(ref.distance - mine.distance, 0.0)
            turn = 0.05 + math.sqrt(2.0 * excess / ref.distance)
            for a, b in zip(mine.normal, ref.normal, strict=True):
                assert math.isclose(a, b, abs_tol=turn)
    if mine.distance > 0.0:
        # The closed form's normal is the direction from its nearest point, exactly.
        away = [(p[k] - q[k]) / mine.distance for k in range(3)]
        for a, b in zip(mine.normal, away, strict=True):
            assert math.isclose(a, b, abs_tol=1e-9)
    else:
        assert math.isclose(mine.distance, ref.distance, abs_tol=tol)


def test_fcl_calls_a_point_just_inside_a_cylinder_outside() -> None:
    """The case hypothesis found: 1.2e-7 m inside a tree's surface the closed form is negative
    and FCL positive, both within FCL's tolerance; the checks above take each sign for what it
    is and still hold."""
    c = Cylinder(1.3, -2.1, 0.5, 0.0, 10.0)
    field = ObstacleField((c,), closed_form=True)
    r = 0.5 - 1.2e-7
    p = (1.3 + r * math.cos(0.3), -2.1 + r * math.sin(0.3), 4.0)
    mine, ref = field.query(0, p), field.query_fcl(0, p)
    assert mine.distance < 0.0 < ref.distance
    assert math.isclose(mine.distance, ref.distance, abs_tol=fcl_tolerance(ref.distance))
    check_against_fcl(c, p)


def test_fcl_turns_the_normal_level_with_a_rim() -> None:
    """The other case hypothesis found: level with the bottom rim of a tree FCL's witness point
    is 0.0125 m round the rim from the nearest point; its distance is 8.4e-4 m long and its
    normal 0.08 off, while the closed form's normal points straight from the rim."""
    c = Cylinder(0.0, 0.0, 0.7421875, 0.0, 5.0)
    p = (0.625, 0.59375, 0.0)
    field = ObstacleField((c,), closed_form=True)
    mine, ref = field.query(0, p), field.query_fcl(0, p)
    assert 5e-4 < ref.distance - mine.distance < fcl_tolerance(ref.distance)
    assert max(abs(a - b) for a, b in zip(mine.normal, ref.normal, strict=True)) > 0.05
    assert mine.normal[2] == 0.0
    check_against_fcl(c, p)


def test_fcl_misses_the_nearest_point_of_a_box_edge() -> None:
    """Why the closed form is not checked for equality with FCL everywhere: level with an edge's
    middle, FCL's GJK returns a corner (2.598 m) where the edge is 2.550 m away."""
    field = ObstacleField((Box((-3.0, 0.0, 1.0), (1.0, 1.0, 1.0)),), closed_form=True)
    assert field.query(0, (0.0, 0.0, 0.0)).distance == math.sqrt(2.5 * 2.5 + 0.5 * 0.5)
    assert field.query_fcl(0, (0.0, 0.0, 0.0)).distance > 2.59


def test_closed_form_cases() -> None:
    """Side, cap, rim and inside of a cylinder; face, edge and inside of a box."""
    f = ObstacleField(
        (Cylinder(0.0, 0.0, 1.0, 0.0, 10.0), Box((10.0, 0.0, 5.0), (2.0, 4.0, 10.0))),
        closed_form=True,
    )
    assert f.query(0, (3.0, 0.0, 5.0)).distance == 2.0
    assert f.query(0, (3.0, 0.0, 5.0)).normal == (1.0, 0.0, 0.0)
    assert f.query(0, (0.5, 0.0, 13.0)).distance == 3.0
    assert f.query(0, (0.5, 0.0, 13.0)).normal == (0.0, 0.0, 1.0)
    assert f.query(0, (4.0, 0.0, 14.0)).distance == 5.0  # rim: 3-4-5
    assert f.query(0, (0.5, 0.0, 5.0)).distance == -0.5
    assert f.query(0, (0.0, 0.0, 9.5)).distance == -0.5  # on the axis: the cap is nearest
    assert f.query(1, (7.0, 0.0, 5.0)).distance == 2.0
    assert f.query(1, (7.0, 0.0, 5.0)).normal == (-1.0, 0.0, 0.0)
    assert f.query(1, (12.0, 3.0, 5.0)).distance == math.sqrt(2.0)
    assert f.query(1, (10.5, 1.0, 5.0)).distance == -0.5
    assert f.query(1, (10.5, 1.0, 5.0)).normal == (1.0, 0.0, 0.0)


@settings(max_examples=150, deadline=None)
@given(obstacles, st.lists(point, min_size=1, max_size=20), st.floats(1.0, 12.0), st.booleans())
def test_within_batch_is_within_per_uav(obs, points, max_range: float, closed: bool) -> None:  # type: ignore[no-untyped-def]
    """Both on a closed-form field (the arrays) and on an FCL one (FCL pair by pair).

    FCL inside an obstacle (EPA) does not repeat itself on a degenerate point (a box's centre
    gives another normal from call to call, a fresh field or not), so on an FCL field the
    points are outside every obstacle.
    """
    if not closed:
        assume(not any(contains(o, p) for o in obs for p in points))
    field = ObstacleField(tuple(obs), closed_form=closed)
    hits = within_batch(field, np.array(points, dtype=float), max_range)
    for i, p in enumerate(points):
        expected = [(h.index, h.distance, h.normal) for h in field.within(p, max_range)]
        assert repr(hits.of(i)) == repr(expected)  # repr tells -0.0 from 0.0
    assert hits.width == max(len(field.within(p, max_range)) for p in points)
    assert (np.diff(hits.uav) >= 0).all()


@settings(max_examples=200, deadline=None)
@given(
    obstacles,
    st.lists(
        st.tuples(point, st.floats(0, 2 * math.pi), st.floats(0.0, 15.0)), min_size=1, max_size=10
    ),
    st.floats(0.0, 2.0),
)
def test_ray_blocked_batch_is_ray_blocked(obs, rays, clearance: float) -> None:  # type: ignore[no-untyped-def]
    field = ObstacleField(tuple(obs))
    origins, directions, lengths, index, expected = [], [], [], [], []
    for p, angle, length in rays:
        # Axis-parallel rays too: the box's slab test has a branch for them.
        for d in ((math.cos(angle), math.sin(angle), 0.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)):
            for j, o in enumerate(obs):
                origins.append(p)
                directions.append(d)
                lengths.append(length)
                index.append(j)
                expected.append(ray_blocked(p, d, length, o, clearance))
    got = ray_blocked_batch(
        field.arrays,
        np.array(index),
        np.array(origins, dtype=float),
        np.array(directions, dtype=float),
        np.array(lengths, dtype=float),
        clearance,
    )
    assert got.tolist() == expected


def table_by_loops(arrays: ObstacleArrays, radius: float) -> list[list[int]]:
    """``ObstacleArrays.table``'s cells as the scalar rule gives them, cell by cell."""
    size = arrays.cell
    reach = radius * (1.0 + 1e-9) + 1e-9
    grow = math.ceil(reach / size) + 1
    flo = np.floor(arrays.lo[:, :2] / size).astype(np.int64) - grow
    fhi = np.floor(arrays.hi[:, :2] / size).astype(np.int64) + grow
    origin = flo.min(axis=0, initial=0)
    shape = fhi.max(axis=0, initial=0) - origin + 1
    cells: list[list[int]] = [[] for _ in range(int(shape[0] * shape[1]) + 1)]
    for j in range(arrays.size):
        lo, hi = arrays.lo[j], arrays.hi[j]
        for ix in range(int(flo[j, 0]), int(fhi[j, 0]) + 1):
            gx = max(lo[0] - (ix + 1) * size, 0.0, ix * size - hi[0])
            for iy in range(int(flo[j, 1]), int(fhi[j, 1]) + 1):
                gy = max(lo[1] - (iy + 1) * size, 0.0, iy * size - hi[1])
                if gx * gx + gy * gy <= reach * reach:
                    cells[(ix - origin[0]) * shape[1] + (iy - origin[1])].append(j)
    return cells


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.one_of(cylinder, box), min_size=0, max_size=14),
    st.floats(0.5, 8.0),
    st.floats(0.0, 12.0),
)
def test_the_cell_table_is_the_scalar_rules(obstacles, cell, radius) -> None:  # type: ignore[no-untyped-def]
    """The array-built table lists, cell by cell and in ascending index, the obstacles the
    scalar loop over each obstacle's cells keeps (padded with -1)."""
    arrays = ObstacleArrays(tuple(obstacles), cell)
    rows, _origin, _shape = arrays.table(radius)
    want = table_by_loops(arrays, radius)
    assert len(rows) == len(want)
    assert rows.shape[1] == max(1, max(len(c) for c in want))
    for r, c in zip(rows.tolist(), want, strict=True):
        assert r == c + [-1] * (len(r) - len(c))
