"""The batched Algorithm 1 gives every UAV bit for bit what the scalar ``swarm_step`` gives.

Bit for bit means the bytes of every float (a ``-0.0`` for a ``+0.0`` fails), for each UAV of
a batch, for N = 1 and for N UAVs stepped together (issue 14: one UAV stepped alone equals
the same UAV stepped inside a batch).
"""

from __future__ import annotations

import struct

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarmnet.core.batch_step import BatchStep, NeighbourSlots, swarm_step_batch
from swarmnet.core.flocking import StepResult, swarm_step
from swarmnet.core.geometry import ObstacleField, contains
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Box, Cylinder, Vec3

coord = st.floats(-30, 30, allow_nan=False, allow_infinity=False)
small = st.floats(-0.4, 0.4, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, st.floats(0, 20, allow_nan=False))
vel = st.tuples(small, small, small)
# Offsets near the separation distance and the coincident case matter most.
near = st.floats(-5, 5, allow_nan=False, allow_infinity=False)
offset = st.one_of(
    st.tuples(near, near, near), st.just((0.0, 0.0, 0.0)), st.tuples(near, near, st.just(0.0))
)
PARAMS = SwarmParams()
OBSTACLE_SETS = (
    (Cylinder(0.0, 0.0, 1.0), Cylinder(6.0, 3.0, 0.5), Cylinder(-4.0, 7.0, 2.0, 2.0, 9.0)),
    (Box((5.0, 0.0, 5.0), (1.0, 20.0, 10.0)), Cylinder(-3.0, -2.0, 0.8)),
    (
        Box((0.0, 8.0, 3.0), (12.0, 0.5, 6.0)),
        Box((-6.0, -6.0, 10.0), (3.0, 3.0, 3.0)),
        Cylinder(2.0, -5.0, 1.5, 0.0, 30.0),
        Cylinder(-8.0, 2.0, 0.3),
    ),
)
# FCL fields (the default) and closed-form ones: the batch must follow either.
FIELDS = (
    None,
    ObstacleField(()),
    *(ObstacleField(obs) for obs in OBSTACLE_SETS),
    *(ObstacleField(obs, closed_form=True) for obs in OBSTACLE_SETS),
)


def bits(v: tuple[float, ...]) -> bytes:
    """The exact bytes of some floats (tells -0.0 from +0.0)."""
    return struct.pack(f"{len(v)}d", *v)


@st.composite
def uav(
    draw: st.DrawFn, field: ObstacleField | None
) -> tuple[Vec3, Vec3, list[Neighbour], dict[int, int]]:
    """One UAV's inputs: position, velocity, neighbours in ascending id, kept sides."""
    ids = sorted(draw(st.sets(st.integers(0, 40), max_size=7)))
    nbs = [Neighbour(i, draw(offset), draw(vel), draw(st.booleans())) for i in ids]
    sides: dict[int, int] = {}
    if field is not None and len(field):
        sides = draw(st.dictionaries(st.integers(0, len(field) - 1), st.sampled_from((-1, 1))))
    return draw(vec), draw(st.one_of(vel, st.just((0.0, 0.0, 0.0)))), nbs, sides


@st.composite
def batch(draw: st.DrawFn) -> tuple[ObstacleField | None, Vec3 | None, list]:
    field = draw(st.sampled_from(FIELDS))
    goal = draw(st.one_of(st.none(), vec))
    uavs = draw(st.lists(uav(field), min_size=1, max_size=6))
    if field is not None and not field.closed_form:
        # FCL inside an obstacle (EPA) does not repeat itself on degenerate points
        # (test_obstacle_arrays): the FCL cases keep the UAVs outside.
        assume(not any(contains(o, u[0]) for o in field.obstacles for u in uavs))
    return field, goal, uavs


def row_bits(step: BatchStep, i: int) -> bytes:
    r = step.result(i)
    f = r.forces
    return bits(
        r.target + r.velocity + f.separation + f.alignment + f.cohesion + f.obstacle + f.navigation
    )


def scalar_bits(r: StepResult) -> bytes:
    f = r.forces
    return bits(
        r.target + r.velocity + f.separation + f.alignment + f.cohesion + f.obstacle + f.navigation
    )


def run_batch(field, goal, uavs, limits=(2.0, 12.0), params=PARAMS) -> BatchStep:  # type: ignore[no-untyped-def]
    return swarm_step_batch(
        np.array([u[0] for u in uavs], dtype=float).reshape(-1, 3),
        np.array([u[1] for u in uavs], dtype=float).reshape(-1, 3),
        NeighbourSlots.from_neighbours([u[2] for u in uavs]),
        field,
        goal,
        limits,
        params,
        [u[3] for u in uavs],
    )


@settings(max_examples=250, deadline=None)
@given(batch())
def test_batch_step_is_the_scalar_step_bit_for_bit(case) -> None:  # type: ignore[no-untyped-def]
    field, goal, uavs = case
    together = run_batch(field, goal, uavs)
    for i, (p, v, nbs, sides) in enumerate(uavs):
        scalar = swarm_step(p, v, nbs, field, goal, (2.0, 12.0), PARAMS, sides)
        assert row_bits(together, i) == scalar_bits(scalar), i
        assert together.sides[i] == scalar.sides
        # The same UAV alone (N = 1) is the same UAV in the batch.
        alone = run_batch(field, goal, [uavs[i]])
        assert row_bits(alone, 0) == row_bits(together, i)
        assert alone.sides[0] == together.sides[i]


@settings(max_examples=100, deadline=None)
@given(batch(), st.floats(0.5, 5.0), st.floats(1.0, 40.0), st.floats(0.0, 0.5))
def test_other_parameters_too(case, braking: float, rate: float, response: float) -> None:  # type: ignore[no-untyped-def]
    """A finite braking deceleration (the look-ahead terms and the braking share of the
    clearance rule, with a lag) and another loop rate."""
    field, goal, uavs = case
    params = SwarmParams(braking_mps2=braking, loop_rate_hz=rate, response_s=response)
    together = run_batch(field, goal, uavs, params=params)
    for i, (p, v, nbs, sides) in enumerate(uavs):
        scalar = swarm_step(p, v, nbs, field, goal, (2.0, 12.0), params, sides)
        assert row_bits(together, i) == scalar_bits(scalar), i
        assert together.sides[i] == scalar.sides


def test_a_difference_is_seen() -> None:
    """The comparison can fail: a neighbour one ulp away changes the bytes."""
    nb = Neighbour(1, (1.0, 0.5, 0.0), (0.1, 0.0, 0.0))
    other = Neighbour(1, (np.nextafter(1.0, 2.0), 0.5, 0.0), (0.1, 0.0, 0.0))
    a = run_batch(None, (20.0, 0.0, 5.0), [((0.0, 0.0, 5.0), (0.1, 0.0, 0.0), [nb], {})])
    b = swarm_step(
        (0.0, 0.0, 5.0), (0.1, 0.0, 0.0), [other], None, (20.0, 0.0, 5.0), (2.0, 12.0), PARAMS
    )
    assert row_bits(a, 0) != scalar_bits(b)
