"""FCL-backed obstacle queries checked against closed forms."""

from __future__ import annotations

import math

import pytest

from swarmnet.core.geometry import ObstacleField, contains, ray_blocked
from swarmnet.core.types import Box, Cylinder


def test_cylinder_distance_outside_inside_and_above() -> None:
    field = ObstacleField((Cylinder(5.0, 0.0, 1.0, 0.0, 10.0),))
    hit = field.query(0, (0.0, 0.0, 5.0))
    assert hit.distance == pytest.approx(4.0, abs=1e-6)
    assert hit.normal == pytest.approx((-1.0, 0.0, 0.0), abs=1e-6)
    inside = field.query(0, (5.5, 0.0, 5.0))
    assert inside.distance == pytest.approx(-0.5, abs=1e-4)
    assert inside.normal[0] == pytest.approx(1.0, abs=1e-3), "normal points out"
    above = field.query(0, (5.0, 3.0, 12.0))
    assert above.distance == pytest.approx(math.hypot(2.0, 2.0), abs=1e-5)


def test_box_distance_and_fresh_results_per_query() -> None:
    field = ObstacleField((Box((10.0, 0.0, 5.0), (1.0, 20.0, 10.0)),))
    assert field.query(0, (0.0, 3.0, 5.0)).distance == pytest.approx(9.5, abs=1e-6)
    # A nearer query followed by a farther one must not keep the old minimum.
    assert field.query(0, (9.0, 0.0, 5.0)).distance == pytest.approx(0.5, abs=1e-6)
    assert field.query(0, (0.0, 0.0, 5.0)).distance == pytest.approx(9.5, abs=1e-6)


def test_within_filters_by_range_and_sorts() -> None:
    trees = tuple(Cylinder(float(x), 0.0, 0.5) for x in (3, 6, 20))
    field = ObstacleField(trees)
    hits = field.within((0.0, 0.0, 5.0), 6.0)
    assert [h.index for h in hits] == [0, 1]
    assert hits[0].distance == pytest.approx(2.5, abs=1e-6)
    assert field.nearest_distance((0.0, 0.0, 5.0)) == pytest.approx(2.5, abs=1e-6)
    assert ObstacleField(()).nearest_distance((0.0, 0.0, 0.0)) == math.inf


def test_ray_blocked_against_cylinder_and_box() -> None:
    tree = Cylinder(10.0, 0.0, 1.0)
    assert ray_blocked((0, 0, 5), (1, 0, 0), 20.0, tree, 0.5)
    assert ray_blocked((0, 1.4, 5), (1, 0, 0), 20.0, tree, 0.5)
    assert not ray_blocked((0, 1.6, 5), (1, 0, 0), 20.0, tree, 0.5)
    assert not ray_blocked((0, 0, 5), (1, 0, 0), 5.0, tree, 0.5), "beyond the ray's length"
    assert not ray_blocked((0, 0, 5), (-1, 0, 0), 20.0, tree, 0.5), "behind"
    wall = Box((10.0, 0.0, 5.0), (1.0, 20.0, 10.0))
    assert ray_blocked((0, 9.0, 5), (1, 0, 0), 20.0, wall, 0.5)
    assert not ray_blocked((0, 11.0, 5), (1, 0, 0), 20.0, wall, 0.5)
    assert not ray_blocked((0, 0.0, 12.0), (1, 0, 0), 20.0, wall, 0.5), "above the wall"


def test_contains_with_margin() -> None:
    assert contains(Cylinder(0, 0, 1.0, 0, 10), (1.2, 0, 5), margin=0.3)
    assert not contains(Cylinder(0, 0, 1.0, 0, 10), (1.2, 0, 5))
    assert contains(Box((0, 0, 0), (2, 2, 2)), (1.1, 0, 0), margin=0.2)


def test_nearest_distance_bounded_and_expanding() -> None:
    field = ObstacleField((Cylinder(100.0, 0.0, 1.0), Cylinder(-30.0, 0.0, 1.0)))
    assert field.nearest_distance((0.0, 0.0, 5.0)) == pytest.approx(29.0, abs=1e-6)
    assert field.nearest_distance((0.0, 0.0, 5.0), max_range=20.0) == math.inf
    assert field.nearest_distance((95.0, 0.0, 5.0), max_range=20.0) == pytest.approx(4.0, abs=1e-6)
