"""Obstacles known a priori (trees = vertical cylinders, walls = boxes): signed distances.

Distances come from python-fcl, the general path; with ``closed_form=True`` cylinders and
boxes are measured in closed form instead (``swarmnet.core.obstacle_arrays``: exact, and one
formula for one UAV here and for N UAVs in the batched step). The batched step gives the same
floats either way (it asks ``query`` per pair on the FCL path). The closed forms are not the
default because they move every trajectory near an obstacle a little (FCL's GJK is up to
1e-4 of the distance long), and one Section-4 case then grazes a neighbour (issue 14:
``forest_goal_planar`` seed 2 multirotor, 0.69 m for 0.70 m). Why FCL at all: the obstacle set
is meant to grow (meshes, rotated walls), and FCL gives one signed-distance query for all
shapes. Pitfalls handled here (DESIGN §5):

* without ``enable_signed_distance`` a penetrating query returns -1 and no points, so it is on;
* in penetration the nearest-point difference points *into* the obstacle, so the sign of the
  distance decides which way is out;
* a reused ``DistanceResult`` keeps an older, smaller minimum, so every query gets a fresh one;
* Halfspace/Plane distance crashes, so walls are thin boxes;
* inside a cylinder near its axis, where the side is the nearest surface (or nearly so),
  every direction round the axis is nearly as near as the nearest and FCL's EPA is slow to
  settle: 0.55 ms at 1e-2 of the radius
  from the axis, 3 ms at 1e-3, 0.1-0.4 s at 1e-5, 1-6 s within 1e-6 (against 5-70 us
  elsewhere), so there (``near_axis``) the closed form answers instead, in 2-3 us: exact,
  and FCL's own floats everywhere else.

A cheap axis-aligned pre-filter keeps FCL calls to the obstacles that can be within range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np

from swarmnet.core.obstacle_arrays import ObstacleArrays, aabb, surface_hit
from swarmnet.core.types import Box, Cylinder, Obstacle, Vec3

# The query point is a sphere this small; its radius is added back to the distance.
_PROBE_RADIUS = 1e-4

AXIS_ZONE_REL = 1e-2
"""``near_axis``'s zone, in radii: closer than this to a cylinder's axis (and not nearer a cap
by more than this), inside it, FCL is not asked. Measured (``benchmarks/bench_fcl_axis.py``,
a tree of radius 1 m): FCL takes 0.55 ms at the zone's edge, 1.4 ms at 3e-3 radii, 18 ms at
1e-4, 92 ms at 1e-5, 1 s at 1e-6 and 3.7 s on the axis; on the axis with a cap nearer by 1e-4
m, 4.7 ms, by 1e-6 m, 3 s. Its distance there is the exact one less 5e-7 m (its EPA's
tolerance); the closed form is exact."""


@dataclass(frozen=True, slots=True)
class SurfaceHit:
    """Nearest surface point of one obstacle to a query point."""

    index: int
    distance: float
    """Signed distance from the query point to the surface, m (negative inside)."""
    point: Vec3
    """Nearest point on the obstacle's surface."""
    normal: Vec3
    """Unit vector from the surface point towards the outside (away from the obstacle)."""


def _fcl_object(obstacle: Obstacle) -> fcl.CollisionObject:
    if isinstance(obstacle, Cylinder):
        height = obstacle.z_max - obstacle.z_min
        centre = np.array([obstacle.x, obstacle.y, (obstacle.z_min + obstacle.z_max) / 2])
        # fcl.Cylinder's axis is its local z and it is centred on its origin.
        return fcl.CollisionObject(fcl.Cylinder(obstacle.radius, height), fcl.Transform(centre))
    return fcl.CollisionObject(fcl.Box(*obstacle.size), fcl.Transform(np.array(obstacle.center)))


def obstacle_centre(obstacle: Obstacle, z: float) -> Vec3:
    """The obstacle's centre line at height ``z`` (cylinder axis; box centre at z)."""
    if isinstance(obstacle, Cylinder):
        return (obstacle.x, obstacle.y, z)
    return (obstacle.center[0], obstacle.center[1], z)


def horizontal_half_width(obstacle: Obstacle, across: Vec3) -> float:
    """Half the obstacle's horizontal extent along unit horizontal direction ``across``."""
    if isinstance(obstacle, Cylinder):
        return obstacle.radius
    return abs(across[0]) * obstacle.size[0] / 2 + abs(across[1]) * obstacle.size[1] / 2


class ObstacleField:
    """All obstacles of a world, with signed-distance queries through FCL.

    A uniform grid over the horizontal plane (cells of ``cell_m``) lists the obstacles whose
    footprint touches each cell, so a query only looks at the obstacles near it: a forest of
    hundreds of trees costs about what a handful does.
    """

    def __init__(
        self, obstacles: tuple[Obstacle, ...], cell_m: float = 5.0, closed_form: bool = False
    ) -> None:
        self.obstacles = obstacles
        self._objects = [_fcl_object(o) for o in obstacles]
        self._boxes = [aabb(o) for o in obstacles]
        self._axis_zones = [axis_zone(o) for o in obstacles]
        self.closed_form = closed_form
        """Cylinders and boxes in closed form (``obstacle_arrays``) rather than through FCL."""
        self.arrays = ObstacleArrays(obstacles, cell_m)
        """The same obstacles as arrays, for ``obstacle_hits.within_batch``."""
        # One probe object moved to each query point: building a CollisionObject and its
        # Transform per query cost half of a query (8.6 against 4.7 us), the distances are
        # the same floats. So a field serves one thread at a time (each loop has its own).
        self._probe = fcl.CollisionObject(fcl.Sphere(_PROBE_RADIUS), fcl.Transform())
        self._request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        self._cell = cell_m
        self._grid: dict[tuple[int, int], list[int]] = {}
        for i, (lo, hi) in enumerate(self._boxes):
            for ix in range(self._ix(lo[0]), self._ix(hi[0]) + 1):
                for iy in range(self._ix(lo[1]), self._ix(hi[1]) + 1):
                    self._grid.setdefault((ix, iy), []).append(i)

    def __len__(self) -> int:
        return len(self.obstacles)

    @property
    def cell_m(self) -> float:
        """The grid's cell, also the first radius ``nearest_distance`` searches."""
        return self._cell

    def _ix(self, coordinate: float) -> int:
        return math.floor(coordinate / self._cell)

    def _candidates(self, p: Vec3, radius: float) -> list[int]:
        """Obstacles whose AABB is closer than ``radius`` to ``p``, in index order."""
        found: set[int] = set()
        grid, size, floor = self._grid, self._cell, math.floor  # the hot path of every loop
        y_cells = range(floor((p[1] - radius) / size), floor((p[1] + radius) / size) + 1)
        for ix in range(floor((p[0] - radius) / size), floor((p[0] + radius) / size) + 1):
            for iy in y_cells:
                cell = grid.get((ix, iy))
                if cell:
                    found.update(cell)
        out = []
        r2 = radius * radius
        boxes = self._boxes
        for i in sorted(found):
            lo, hi = boxes[i]
            # Distance to the AABB is a lower bound on the distance to the shape.
            dx = max(lo[0] - p[0], 0.0, p[0] - hi[0])
            dy = max(lo[1] - p[1], 0.0, p[1] - hi[1])
            dz = max(lo[2] - p[2], 0.0, p[2] - hi[2])
            if dx * dx + dy * dy + dz * dz < r2:
                out.append(i)
        return out

    def within(self, p: Vec3, max_range: float) -> list[SurfaceHit]:
        """Every obstacle whose surface is closer than ``max_range`` to ``p``, nearest first."""
        hits = [self.query(i, p) for i in self._candidates(p, max_range)]
        hits = [h for h in hits if h.distance < max_range]
        hits.sort(key=lambda h: h.distance)
        return hits

    def nearest_distance(self, p: Vec3, max_range: float = math.inf) -> float:
        """Signed distance from ``p`` to the closest obstacle surface.

        ``inf`` if there is none, or none closer than ``max_range`` (a bound keeps the query
        local, which is what the per-loop safety checks need).
        """
        if not self.obstacles:
            return math.inf
        radius = min(self._cell, max_range)
        while True:
            candidates = self._candidates(p, radius)
            if candidates:
                best = min(self.query(i, p).distance for i in candidates)
                # Exact once the best lies inside the searched radius: anything nearer
                # would have been a candidate.
                if best <= radius:
                    return best
            if radius >= max_range:
                return math.inf
            if radius > 1e6:
                return min(self.query(i, p).distance for i in range(len(self.obstacles)))
            radius = min(radius * 2.0, max_range)

    def query(self, index: int, p: Vec3) -> SurfaceHit:
        """Signed distance, nearest surface point and outward normal of obstacle ``index``.

        With ``closed_form``, cylinders and boxes by ``obstacle_arrays.surface_hit``; through
        FCL otherwise.
        """
        if self.closed_form:
            obstacle = self.obstacles[index]
            if isinstance(obstacle, (Cylinder, Box)):
                distance, point, normal = surface_hit(obstacle, p)
                return SurfaceHit(index, distance, point, normal)
        return self.query_fcl(index, p)

    def distance_fcl(self, index: int, p: Vec3) -> float:
        """``query_fcl(index, p).distance`` alone: the same FCL call and the same float."""
        zone = self._axis_zones[index]
        if zone is not None and near_axis(zone, p):
            return surface_hit(self.obstacles[index], p)[0]
        self._probe.setTranslation(np.array(p, dtype=float))
        raw = fcl.distance(self._probe, self._objects[index], self._request, fcl.DistanceResult())
        return float(raw) + _PROBE_RADIUS

    def query_fcl(self, index: int, p: Vec3) -> SurfaceHit:
        """``query`` through FCL: the general path (the default), and the closed forms'
        reference. Near a cylinder's axis inside it (``near_axis``), where FCL takes up to
        seconds, the closed form (``obstacle_arrays.surface_hit``) instead."""
        zone = self._axis_zones[index]
        if zone is not None and near_axis(zone, p):
            return SurfaceHit(index, *surface_hit(self.obstacles[index], p))
        self._probe.setTranslation(np.array(p, dtype=float))
        result = fcl.DistanceResult()  # fresh every time: a reused one keeps an old minimum
        raw = fcl.distance(self._probe, self._objects[index], self._request, result)
        q = result.nearest_points[1]
        point: Vec3 = (float(q[0]), float(q[1]), float(q[2]))
        # Outside, FCL measures from the probe's surface; inside, the depth includes it: +r both.
        distance = float(raw) + _PROBE_RADIUS
        dx, dy, dz = p[0] - point[0], p[1] - point[1], p[2] - point[2]
        if distance < 0:
            # Inside: the surface point lies outward from p, so the normal is p -> q.
            dx, dy, dz = -dx, -dy, -dz
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        if n < 1e-9:
            c = obstacle_centre(self.obstacles[index], p[2])
            dx, dy, dz = p[0] - c[0], p[1] - c[1], 0.0
            n = math.hypot(dx, dy) or 1.0
        return SurfaceHit(index, distance, point, (dx / n, dy / n, dz / n))


AxisZone = tuple[float, float, float, float, float, float]
"""A cylinder's ``(x, y, radius, z_min, z_max, width)``: what ``near_axis`` compares."""


def axis_zone(obstacle: Obstacle) -> AxisZone | None:
    """What ``near_axis`` needs of a cylinder (None for a box: FCL is fast in every box)."""
    if not isinstance(obstacle, Cylinder):
        return None
    o = obstacle
    return (o.x, o.y, o.radius, o.z_min, o.z_max, AXIS_ZONE_REL * o.radius)


def near_axis(zone: AxisZone, p: Vec3) -> bool:
    """Whether ``p`` is in a cylinder's degenerate zone for FCL: inside it, within ``width``
    (``AXIS_ZONE_REL`` radii) of its axis, and its side no farther than the nearer cap plus
    ``width``. There every direction round the axis is within a hair of the nearest, and
    FCL's EPA takes milliseconds to seconds (``AXIS_ZONE_REL``). NaN: False.
    """
    x, y, radius, z_min, z_max, width = zone
    dx, dy = p[0] - x, p[1] - y
    rho2 = dx * dx + dy * dy
    if not rho2 < width * width:
        return False
    cap_depth = min(p[2] - z_min, z_max - p[2])
    # The side's depth is radius - rho; within the zone it is above radius - 2 * width > 0,
    # so this also says that p is between the caps.
    return cap_depth > radius - math.sqrt(rho2) - width


def contains(obstacle: Obstacle, p: Vec3, margin: float = 0.0) -> bool:
    """Whether ``p`` lies inside ``obstacle`` grown by ``margin`` (closed form, for validation)."""
    if isinstance(obstacle, Cylinder):
        inside_z = obstacle.z_min - margin <= p[2] <= obstacle.z_max + margin
        return inside_z and math.hypot(p[0] - obstacle.x, p[1] - obstacle.y) <= (
            obstacle.radius + margin
        )
    assert isinstance(obstacle, Box)
    return all(abs(p[k] - obstacle.center[k]) <= obstacle.size[k] / 2 + margin for k in range(3))


def ray_blocked(
    origin: Vec3, direction: Vec3, length: float, obstacle: Obstacle, clearance: float
) -> bool:
    """Whether the horizontal ray from ``origin`` along unit ``direction`` (length ``length``)
    meets the obstacle's footprint grown by ``clearance``, at the origin's height.

    A closed form on the 2D footprint (circle or rectangle), cheap enough to run for every
    obstacle in look-ahead range each loop.
    """
    if isinstance(obstacle, Cylinder):
        z_lo, z_hi = obstacle.z_min, obstacle.z_max
    else:
        z_lo = obstacle.center[2] - obstacle.size[2] / 2
        z_hi = obstacle.center[2] + obstacle.size[2] / 2
    if not z_lo - clearance <= origin[2] <= z_hi + clearance:
        return False
    dx, dy = direction[0], direction[1]
    if isinstance(obstacle, Cylinder):
        rx, ry = obstacle.x - origin[0], obstacle.y - origin[1]
        radius = obstacle.radius + clearance
        along = rx * dx + ry * dy
        lateral_sq = (rx * rx + ry * ry) - along * along
        if lateral_sq > radius * radius:
            return False
        half_chord = math.sqrt(radius * radius - lateral_sq)
        return along + half_chord > 0.0 and along - half_chord < length
    # Slab test against the grown rectangle.
    t_enter, t_exit = 0.0, length
    for o, d, c, half in (
        (origin[0], dx, obstacle.center[0], obstacle.size[0] / 2 + clearance),
        (origin[1], dy, obstacle.center[1], obstacle.size[1] / 2 + clearance),
    ):
        if abs(d) < 1e-12:
            if abs(o - c) > half:
                return False
            continue
        t1, t2 = (c - half - o) / d, (c + half - o) / d
        if t1 > t2:
            t1, t2 = t2, t1
        t_enter, t_exit = max(t_enter, t1), min(t_exit, t2)
        if t_enter > t_exit:
            return False
    return True
