"""``steering_hits`` leaves out only hits whose terms are zero: the obstacle force and the sides
``obstacle_force_batch`` gives from it are those it gives from every hit (``within_batch``),
bit for bit, and FCL is asked about fewer pairs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.core.batch_obstacle import obstacle_force_batch, steering_hits
from swarmnet.core.geometry import ObstacleField, contains
from swarmnet.core.obstacle_hits import within_batch
from swarmnet.core.params import ObstacleParams
from swarmnet.core.types import Box, Cylinder

coord = st.floats(-20, 20, allow_nan=False, allow_infinity=False)
cylinder = st.builds(Cylinder, coord, coord, st.floats(0.2, 2.0), st.floats(-1.0, 3.0),
                     st.floats(4.0, 15.0))  # fmt: skip
box = st.builds(
    Box,
    st.tuples(coord, coord, st.floats(0, 8)),
    st.tuples(st.floats(0.3, 10.0), st.floats(0.3, 10.0), st.floats(1.0, 12.0)),
)
params = st.builds(
    ObstacleParams,
    range_m=st.floats(0.5, 9.0),
    lookahead_m=st.floats(0.5, 9.0),
    tangential_gain=st.sampled_from((0.0, 1.5)),
)


def force(field, position, heading, reach, hits, p: ObstacleParams, sides):  # type: ignore[no-untyped-def]
    n = len(position)
    rng = np.random.default_rng(1)
    group = (
        rng.uniform(-10, 10, (n, 2)),
        rng.uniform(0, 5, n),
        rng.uniform(-0.3, 0.3, (n, 3)),
        rng.uniform(-1, 1, (n, 2)),
        rng.integers(1, 6, n),
    )
    strength = rng.uniform(0, 1, n)
    return obstacle_force_batch(position, position * 0.01, heading, lambda: strength, reach,
                                lambda: group, hits, field.arrays, p, sides, 0.3)  # fmt: skip


@settings(max_examples=120, deadline=None)
@given(
    st.lists(st.one_of(cylinder, box), min_size=1, max_size=14),
    st.integers(0, 2**32 - 1),
    params,
    st.booleans(),
)
def test_the_force_and_sides_are_those_of_every_hit(obstacles, seed: int, p, goal: bool) -> None:  # type: ignore[no-untyped-def]
    field = ObstacleField(tuple(obstacles))
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    position = np.column_stack([rng.uniform(-25, 25, (n, 2)), rng.uniform(0, 12, n)])
    # FCL inside an obstacle is not repeatable on degenerate points: keep the UAVs outside.
    outside = [not any(contains(o, tuple(q)) for o in obstacles) for q in position.tolist()]
    position = position[outside]
    if not len(position):
        return
    n = len(position)
    heading = rng.uniform(-30, 30, (n, 3))
    heading[rng.random(n) < 0.1] = 0.0  # no heading: only the repulsion counts
    reach = rng.uniform(0.0, 12.0, n) if goal else np.full(n, np.inf)
    sides = [{int(k): int(rng.choice((-1, 1)))} for k in rng.integers(0, len(obstacles), n)]
    every = within_batch(field, position, max(p.range_m, p.lookahead_m))
    felt = steering_hits(field, position, heading, reach, p)
    assert len(felt.uav) <= len(every.uav)
    want, want_sides = force(field, position, heading, reach, every, p, sides)
    got, got_sides = force(field, position, heading, reach, felt, p, sides)
    assert want.tobytes() == got.tobytes()
    assert want_sides == got_sides


def test_far_and_unblocking_hits_cost_no_fcl_call() -> None:
    # A tree 5 m to the side (within the 8 m look-ahead, outside the 3 m range), one 5 m
    # ahead on the way, one 2 m behind (within range: pushes).
    trees = (Cylinder(0.0, 5.0, 0.5), Cylinder(5.0, 0.0, 0.5), Cylinder(-2.5, 0.0, 0.5))
    field = ObstacleField(trees)
    p = ObstacleParams()
    position = np.array([[0.0, 0.0, 5.0]])
    felt = steering_hits(field, position, np.array([[10.0, 0.0, 0.0]]), np.array([10.0]), p)
    every = within_batch(field, position, max(p.range_m, p.lookahead_m))
    assert sorted(every.index.tolist()) == [0, 1, 2]
    assert felt.index.tolist() == [2, 1]  # nearest first
    closed = replace(p, tangential_gain=0.0)
    felt = steering_hits(field, position, np.array([[10.0, 0.0, 0.0]]), np.array([10.0]), closed)
    assert felt.index.tolist() == [2]
