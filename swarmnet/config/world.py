"""The world of a scenario: altitude limits, obstacles, a seeded forest, the goal, the spawns.

Everything random (the forest's trees, the UAVs' spawn points) is drawn from streams of the
scenario's seeds (``swarmnet.core.odometry.stream_seed``), so a scenario file is one world.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence
from typing import Any

from swarmnet.config.fields import read_int, read_number, read_vec3
from swarmnet.core.geometry import contains
from swarmnet.core.odometry import stream_seed
from swarmnet.core.types import Box, Cylinder, Obstacle, Vec3
from swarmnet.errors import ConfigError
from swarmnet.scenario import Goal
from swarmnet.toml_table import read_table

MAX_UAVS = 5000
"""More UAVs than this is taken as a typo: ``swarm sim`` holds about 0.6 KB per UAV pair
(radio links, neighbour tables; measured at 100 and 300 UAVs), some 15 GB at 5000, and the
streamed evaluation about 0.1 GB at 5000 UAVs x 600 loops (benchmarks/bench_evaluator.py)."""

MAX_PROCESS_UAVS = 500
"""``swarm run`` starts one OS process per UAV (about 60 MB each): at most this many."""

STREAM_SPAWN = 2
STREAM_FOREST = 3


def parse_altitude(value: object, mode: str) -> tuple[float, float]:
    """``[altitude]`` as (min, max) m; planar mode flies at one altitude (min == max)."""
    t = read_table(value, "altitude", {"min_m", "max_m"})
    lo = read_number(t, "min_m", 5.0, lo=0.0, hi=1e4, path="altitude.min_m")
    hi = read_number(
        t, "max_m", lo if mode == "planar" else 10.0, lo=0.0, hi=1e4, path="altitude.max_m"
    )
    if lo > hi:
        raise ConfigError(f"altitude.min_m: must be <= altitude.max_m ({hi}), got {lo}")
    if mode == "planar" and lo != hi:
        raise ConfigError(
            f"altitude: planar mode flies at one altitude, so min_m must equal max_m, "
            f"got min_m={lo}, max_m={hi}"
        )
    return (lo, hi)


def parse_obstacles(value: object) -> list[Obstacle]:
    """The ``[[obstacles]]`` array: cylinders and boxes, sizes in m."""
    if not isinstance(value, list):
        raise ConfigError(f"obstacles: must be an array of tables, got {value!r}")
    out: list[Obstacle] = []
    for i, item in enumerate(value):
        path = f"obstacles[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{path}: must be a table, got {item!r}")
        kind = item.get("type")
        if kind == "cylinder":
            t = read_table(item, path, {"type", "x", "y", "radius_m", "z_min_m", "z_max_m"})
            xy = read_vec3([t.get("x"), t.get("y"), 0.0], path)
            radius = read_number(
                t, "radius_m", 1.0, lo=0.0, hi=1e3, strict_lo=True, path=f"{path}.radius_m"
            )
            z_min = read_number(t, "z_min_m", 0.0, lo=-1e4, hi=1e4, path=f"{path}.z_min_m")
            z_max = read_number(t, "z_max_m", 30.0, lo=-1e4, hi=1e4, path=f"{path}.z_max_m")
            if z_max <= z_min:
                raise ConfigError(f"{path}.z_max_m: must be > z_min_m ({z_min}), got {z_max}")
            out.append(Cylinder(xy[0], xy[1], radius, z_min, z_max))
        elif kind == "box":
            t = read_table(item, path, {"type", "center", "size"})
            center = read_vec3(t.get("center"), f"{path}.center")
            size = read_vec3(t.get("size"), f"{path}.size")
            if min(size) <= 0:
                raise ConfigError(f"{path}.size: every side must be > 0 m, got {list(size)}")
            out.append(Box(center, size))
        else:
            raise ConfigError(f'{path}.type: must be "cylinder" or "box", got {kind!r}')
    return out


def generate_forest(value: object, table: Mapping[str, Any], seed: int) -> list[Obstacle]:
    """A seeded forest: trees placed at random with a minimum trunk-to-trunk gap.

    The layout has its own ``layout_seed`` (default 0), not the scenario seed, so every seed
    of a scenario flies through the same forest, as the thesis's runs do.
    """
    keys = {"area", "count", "radius_m", "min_gap_m", "clear_m", "layout_seed", "height_m"}
    t = read_table(value, "forest", keys)
    area = t.get("area")
    if not isinstance(area, list) or len(area) != 4:
        raise ConfigError(f"forest.area: must be [x_min, y_min, x_max, y_max], got {area!r}")
    x0, y0, x1, y1 = (
        read_number({"v": a}, "v", 0, lo=-1e5, hi=1e5, path="forest.area") for a in area
    )
    if x1 <= x0 or y1 <= y0:
        raise ConfigError(f"forest.area: must have x_max > x_min and y_max > y_min, got {area}")
    count = read_int(t, "count", 20, lo=0, hi=10_000)
    radii = t.get("radius_m", [0.3, 0.6])
    if (
        not isinstance(radii, list)
        or len(radii) != 2
        or not all(isinstance(r, int | float) and not isinstance(r, bool) for r in radii)
        or not 0 < radii[0] <= radii[1]
    ):
        raise ConfigError(f"forest.radius_m: must be [min, max] with 0 < min <= max, got {radii!r}")
    gap = read_number(t, "min_gap_m", 4.0, lo=0.0, hi=1e3, path="forest.min_gap_m")
    clear = read_number(t, "clear_m", 6.0, lo=0.0, hi=1e4, path="forest.clear_m")
    height = read_number(
        t, "height_m", 30.0, lo=0.0, hi=1e4, strict_lo=True, path="forest.height_m"
    )
    layout_seed = read_int(t, "layout_seed", 0, lo=0, hi=2**31 - 1)
    keep_clear: list[tuple[float, float]] = []
    for i, g in enumerate(table.get("groups") or []):
        if isinstance(g, Mapping) and "center" in g:
            c = read_vec3(g["center"], f"groups[{i}].center")
            keep_clear.append((c[0], c[1]))
    goal = table.get("goal")
    if isinstance(goal, Mapping) and "position" in goal:
        c = read_vec3(goal["position"], "goal.position")
        keep_clear.append((c[0], c[1]))
    rng = random.Random(stream_seed(layout_seed, 0, STREAM_FOREST))
    trees: list[Cylinder] = []
    for _ in range(count * 200):
        if len(trees) == count:
            break
        r = rng.uniform(float(radii[0]), float(radii[1]))
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if any(math.hypot(x - cx, y - cy) < clear + r for cx, cy in keep_clear):
            continue
        if any(math.hypot(x - t_.x, y - t_.y) < r + t_.radius + gap for t_ in trees):
            continue
        trees.append(Cylinder(x, y, r, 0.0, height))
    if len(trees) < count:
        raise ConfigError(
            f"forest.count: only {len(trees)} of {count} trees fit in the area with "
            f"min_gap_m={gap}; enlarge forest.area or lower forest.count"
        )
    return list(trees)


def parse_goal(
    value: object, obstacles: Sequence[Obstacle], altitude: tuple[float, float], radius: float
) -> Goal:
    """``[goal]``: a position within the altitude limits and outside every obstacle."""
    t = read_table(value, "goal", {"position", "tolerance_m"})
    position = read_vec3(t.get("position"), "goal.position")
    tolerance = read_number(
        t, "tolerance_m", 5.0, lo=0.0, hi=1e4, strict_lo=True, path="goal.tolerance_m"
    )
    if not altitude[0] <= position[2] <= altitude[1]:
        raise ConfigError(
            f"goal.position[2]: must be within the altitude limits {list(altitude)}, "
            f"got {position[2]}"
        )
    for i, o in enumerate(obstacles):
        if contains(o, position, radius):
            raise ConfigError(f"goal.position: lies inside obstacle {i}, got {list(position)}")
    return Goal(position, tolerance)


def place_groups(
    value: object,
    seed: int,
    altitude: tuple[float, float],
    obstacles: Sequence[Obstacle],
    radius: float,
) -> tuple[tuple[int, ...], tuple[Vec3, ...], tuple[tuple[int, ...], ...]]:
    """UAV ids, spawn positions and groups. Spawns are drawn per group from the scenario seed."""
    if value is None:
        raise ConfigError("groups: missing; add at least one [[groups]] table with count")
    if not isinstance(value, list) or not value:
        raise ConfigError(f"groups: must be a non-empty array of tables, got {value!r}")
    ids: list[int] = []
    positions: list[Vec3] = []
    groups: list[tuple[int, ...]] = []
    for gi, item in enumerate(value):
        path = f"groups[{gi}]"
        t = read_table(item, path, {"count", "center", "spread_m", "min_spacing_m", "positions"})
        if "positions" in t:
            raw = t["positions"]
            if not isinstance(raw, list) or not raw:
                raise ConfigError(f"{path}.positions: must be a non-empty array, got {raw!r}")
            spawn = [read_vec3(p, f"{path}.positions[{i}]") for i, p in enumerate(raw)]
        else:
            count = t.get("count")
            if isinstance(count, bool) or not isinstance(count, int):
                raise ConfigError(f"{path}.count: must be an integer, got {count!r}")
            if count < 1:
                raise ConfigError(f"{path}.count: must be at least 1 UAV, got {count}")
            if len(ids) + count > MAX_UAVS:
                raise ConfigError(f"{path}.count: at most {MAX_UAVS} UAVs in all, got {count}")
            center = read_vec3(t.get("center", [0.0, 0.0, altitude[0]]), f"{path}.center")
            spread = read_number(t, "spread_m", 5.0, lo=0.0, hi=1e4, path=f"{path}.spread_m")
            spacing = read_number(
                t, "min_spacing_m", 1.5, lo=0.0, hi=1e3, path=f"{path}.min_spacing_m"
            )
            rng = random.Random(stream_seed(seed, gi, STREAM_SPAWN))
            spawn = _spawn(rng, count, center, spread, spacing, altitude, path)
        if len(ids) + len(spawn) > MAX_UAVS:
            raise ConfigError(
                f"{path}: at most {MAX_UAVS} UAVs in all, got {len(ids) + len(spawn)}"
            )
        group = []
        for i, p in enumerate(spawn):
            p = (p[0], p[1], min(max(p[2], altitude[0]), altitude[1]))
            for oi, o in enumerate(obstacles):
                if contains(o, p, radius):
                    raise ConfigError(
                        f"{path}: UAV {i} spawns inside obstacle {oi} at {[round(c, 2) for c in p]}"
                    )
            uid = len(ids)
            ids.append(uid)
            positions.append(p)
            group.append(uid)
        groups.append(tuple(group))
    return tuple(ids), tuple(positions), tuple(groups)


def _spawn(
    rng: random.Random,
    count: int,
    center: Vec3,
    spread: float,
    spacing: float,
    altitude: tuple[float, float],
    path: str,
) -> list[Vec3]:
    """``count`` points uniform in the box centre ± spread (z ± spread/2 within the limits)."""
    z_lo = max(altitude[0], center[2] - spread / 2)
    z_hi = min(altitude[1], center[2] + spread / 2)
    points: list[Vec3] = []
    for _ in range(count * 1000):
        if len(points) == count:
            return points
        p = (
            center[0] + rng.uniform(-spread, spread),
            center[1] + rng.uniform(-spread, spread),
            rng.uniform(z_lo, z_hi) if z_hi > z_lo else z_lo,
        )
        if all(math.dist(p, q) >= spacing for q in points):
            points.append(p)
    raise ConfigError(
        f"{path}: cannot place {count} UAVs {spacing} m apart within spread_m={spread}; "
        "raise spread_m or lower min_spacing_m"
    )
