"""Hypothesis properties of Algorithm 1: bounded, finite, symmetric, order-independent."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.core.flocking import swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import Neighbour, separation_force
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Cylinder, norm

coord = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
vec = st.tuples(coord, coord, coord)
small = st.floats(-1, 1, allow_nan=False, allow_infinity=False)
velocity = st.tuples(small, small, small)
PARAMS = SwarmParams()
FIELD = ObstacleField((Cylinder(0.0, 0.0, 1.0), Cylinder(10.0, 5.0, 0.5)))


@st.composite
def neighbours(draw: st.DrawFn) -> list[Neighbour]:
    n = draw(st.integers(0, 8))
    return [Neighbour(i + 1, draw(vec), draw(velocity)) for i in range(n)]


@settings(max_examples=300, deadline=None)
@given(vec, velocity, neighbours(), st.one_of(st.none(), vec))
def test_step_is_finite_and_bounded(p, v, nbs, goal) -> None:
    r = swarm_step(p, v, nbs, FIELD, goal, (-60.0, 60.0), PARAMS)
    assert all(math.isfinite(c) for c in r.target + r.velocity)
    assert norm(r.velocity) <= PARAMS.loop_distance_m + 1e-12
    assert -60.0 <= r.target[2] <= 60.0


@settings(max_examples=200, deadline=None)
@given(vec)
def test_separation_between_two_is_antisymmetric(offset) -> None:
    a = separation_force([Neighbour(2, offset, (0, 0, 0))], PARAMS.separation)
    b = separation_force(
        [Neighbour(1, (-offset[0], -offset[1], -offset[2]), (0, 0, 0))], PARAMS.separation
    )
    if norm(offset) > 1e-6:
        assert all(math.isclose(x, -y, abs_tol=1e-12) for x, y in zip(a, b, strict=True))


def close(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Equal up to the rounding of a sum taken in another order."""
    return all(math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9) for x, y in zip(a, b, strict=True))


@settings(max_examples=200, deadline=None)
@given(velocity, neighbours())
def test_separation_never_pulls_closer(v, nbs) -> None:
    # Each neighbour's push points away from it, however many neighbours there are ...
    pushes = [separation_force([nb], PARAMS.separation, v, 0.5) for nb in nbs]
    for nb, f in zip(nbs, pushes, strict=True):
        if norm(nb.offset) > 1e-6:
            assert f[0] * nb.offset[0] + f[1] * nb.offset[1] + f[2] * nb.offset[2] <= 1e-12
    # ... and the force of all of them is the sum of those pushes.
    total = separation_force(nbs, PARAMS.separation, v, 0.5)
    summed = tuple(sum(f[i] for f in pushes) for i in range(3))
    assert close(total, summed)


@settings(max_examples=200, deadline=None)
@given(vec, velocity, neighbours(), st.one_of(st.none(), vec), st.randoms(use_true_random=False))
def test_step_is_independent_of_the_neighbours_order(p, v, nbs, goal, rng) -> None:
    shuffled = list(nbs)
    rng.shuffle(shuffled)
    # Without obstacles: a side choice at an exact tie may flip with the rounding of a sum.
    a = swarm_step(p, v, nbs, None, goal, (-60.0, 60.0), PARAMS)
    b = swarm_step(p, v, shuffled, None, goal, (-60.0, 60.0), PARAMS)
    assert close(a.target, b.target) and close(a.velocity, b.velocity)
    for force in ("separation", "cohesion", "alignment", "navigation"):
        assert close(getattr(a.forces, force), getattr(b.forces, force)), force
