"""Inside a cylinder near its axis: an answer at once, exact, and FCL's floats everywhere else.

FCL's EPA took 1.3-6 s for one query at (0, 0, 1.9) in a tree of radius 1 at the origin (and
test_step_is_finite_and_bounded 1-94 s where hypothesis drew such points); ``near_axis``
hands that zone to the closed form. CPU time, not wall time, bounds the queries here, so a
loaded machine does not fail them; the old code spent seconds of CPU on each.
"""

from __future__ import annotations

import math
import time

import fcl
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.core.batch_distance import SMALL_N, nearest_distance_batch
from swarmnet.core.geometry import AXIS_ZONE_REL, ObstacleField, axis_zone, near_axis
from swarmnet.core.obstacle_arrays import surface_hit
from swarmnet.core.obstacle_hits import within_batch
from swarmnet.core.types import Box, Cylinder

TREE = Cylinder(0.0, 0.0, 1.0, 0.0, 30.0)

# Each took FCL 0.3-6 s before: on the axis, within 1e-5 of it, and on the axis with a cap
# nearer than the side by only 1e-6 m.
AXIS_POINTS = [
    (0.0, 0.0, 1.9),
    (0.0, 0.0, 15.0),
    (1e-6, 0.0, 1.9),
    (0.0, -1e-5, 1.9),
    (0.0, 0.0, 29.000001),
    (0.0, 0.0, 0.999999),
]
# The side is 1 - rho away, the caps as far as they are where they are nearer.
AXIS_DISTANCES = [-1.0, -1.0, 1e-6 - 1.0, 1e-5 - 1.0, 29.000001 - 30.0, 0.0 - 0.999999]


def fcl_own(obstacle: Cylinder | Box, p: tuple[float, float, float]) -> tuple[float, tuple]:
    """FCL's raw answer, built here from scratch: (distance, nearest point on the obstacle)."""
    if isinstance(obstacle, Cylinder):
        height = obstacle.z_max - obstacle.z_min
        centre = np.array([obstacle.x, obstacle.y, (obstacle.z_min + obstacle.z_max) / 2])
        shape = fcl.CollisionObject(fcl.Cylinder(obstacle.radius, height), fcl.Transform(centre))
    else:
        shape = fcl.CollisionObject(
            fcl.Box(*obstacle.size), fcl.Transform(np.array(obstacle.center))
        )
    probe = fcl.CollisionObject(fcl.Sphere(1e-4), fcl.Transform(np.array(p, dtype=float)))
    request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    result = fcl.DistanceResult()
    raw = fcl.distance(probe, shape, request, result)
    return float(raw) + 1e-4, tuple(float(c) for c in result.nearest_points[1])


def test_points_on_a_cylinders_axis_are_answered_at_once_and_exactly() -> None:
    field = ObstacleField((TREE, Cylinder(10.0, 5.0, 0.5)))
    start = time.process_time()
    hits = [field.query_fcl(0, p) for p in AXIS_POINTS]
    distances = [field.distance_fcl(0, p) for p in AXIS_POINTS]
    spent = time.process_time() - start
    assert spent < 0.2, f"{len(AXIS_POINTS)} axis queries took {spent:.2f} s of CPU"
    assert [h.distance for h in hits] == AXIS_DISTANCES
    assert distances == [h.distance for h in hits]
    assert hits[0].normal == (1.0, 0.0, 0.0) == hits[1].normal  # any horizontal one is right
    assert hits[2].normal == (1.0, 0.0, 0.0) and hits[3].normal == (0.0, -1.0, 0.0)
    assert hits[4].normal == (0.0, 0.0, 1.0) and hits[5].normal == (0.0, 0.0, -1.0)
    assert hits[0].point == (1.0, 0.0, 1.9) and hits[4].point == (0.0, 0.0, 30.0)


def test_the_searches_and_the_batch_answer_there_too() -> None:
    """``nearest_distance``, ``within``, ``nearest_distance_batch`` (array path) and
    ``within_batch`` all reach FCL through ``query_fcl`` / ``distance_fcl``."""
    field = ObstacleField((TREE, Cylinder(10.0, 5.0, 0.5)))
    points = np.array((AXIS_POINTS * 4)[: SMALL_N + 4], dtype=float)
    start = time.process_time()
    scalar = [field.nearest_distance(tuple(p), 8.0) for p in points.tolist()]
    batch = nearest_distance_batch(field, points, 8.0).tolist()
    hits = within_batch(field, points, 8.0)
    within = [field.within(tuple(p), 8.0) for p in points.tolist()]
    spent = time.process_time() - start
    assert spent < 0.5, f"the searches took {spent:.2f} s of CPU"
    assert batch == scalar
    assert scalar[:6] == AXIS_DISTANCES
    for i, found in enumerate(within):
        assert hits.of(i) == [(h.index, h.distance, h.normal) for h in found]


def test_outside_the_zone_the_answer_is_fcls_own() -> None:
    """Just outside the zone (farther from the axis, or a cap nearer by more than the zone's
    width), at a tree's surface and outside, a box's inside: FCL's floats, bit for bit."""
    width = AXIS_ZONE_REL * TREE.radius
    points = [
        (1.5 * width, 0.0, 1.9),
        (0.0, -1.01 * width, 15.0),
        (0.0, 0.0, 29.0 + 1.5 * width),
        (0.0, 0.0, 0.5),
        (0.5, 0.2, 3.0),
        (1.3, 0.0, 5.0),
        (0.0, 0.0, 31.0),
        (0.0, 0.0, -0.5),
    ]
    field = ObstacleField((TREE,))
    for p in points:
        assert not near_axis(axis_zone(TREE), p)  # type: ignore[arg-type]
        distance, point = fcl_own(TREE, p)
        assert field.query_fcl(0, p).distance == distance == field.distance_fcl(0, p)
        assert field.query_fcl(0, p).point == point
    wall = Box((0.0, 0.0, 2.0), (0.2, 4.0, 4.0))
    assert axis_zone(wall) is None
    assert (
        ObstacleField((wall,)).query_fcl(0, (0.0, 0.0, 2.0)).distance
        == fcl_own(wall, (0.0, 0.0, 2.0))[0]
    )


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.1, 3.0),
    st.floats(0.0, 0.999),
    st.floats(0.0, 2 * math.pi),
    st.floats(0.0, 1.0),
    st.floats(0.5, 20.0),
)
def test_in_the_zone_the_closed_form_answers(radius, rel, angle, depth, height) -> None:  # type: ignore[no-untyped-def]
    """Anywhere in the zone (drawn over it: distance to the axis, angle, height): the closed
    form's floats: distance, point and normal."""
    tree = Cylinder(2.0, -3.0, radius, 1.0, 1.0 + height)
    width = AXIS_ZONE_REL * radius
    rho = rel * width
    z = 1.0 + depth * height
    p = (2.0 + rho * math.cos(angle), -3.0 + rho * math.sin(angle), z)
    field = ObstacleField((tree,))
    zone = axis_zone(tree)
    assert zone is not None
    if not near_axis(zone, p):
        # Only where a cap is nearer than the side by more than the zone's width.
        dx, dy = p[0] - 2.0, p[1] + 3.0
        assert min(z - tree.z_min, tree.z_max - z) <= radius - math.sqrt(dx * dx + dy * dy) - width
        return
    start = time.process_time()
    hit = field.query_fcl(0, p)
    assert time.process_time() - start < 0.05
    distance, point, normal = surface_hit(tree, p)
    assert (hit.distance, hit.point, hit.normal) == (distance, point, normal)
    assert field.distance_fcl(0, p) == distance < 0.0
    assert math.isclose(math.sqrt(sum(c * c for c in normal)), 1.0, abs_tol=1e-12)
