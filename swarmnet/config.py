"""Scenario files (TOML) to ``Scenario`` objects, with errors that name the key and the value.

Format (docs/scenarios.md has the full reference)::

    name = "cylinder_planar_5"      # defaults to the file name
    mode = "planar"                 # "planar" (constant altitude) or "3d"
    seed = 1
    duration_s = 80.0
    [altitude]  min_m = 5.0  max_m = 5.0
    [[groups]]  count = 5  center = [0, 0, 5]  spread_m = 5.0
    [goal]      position = [50, 0, 5]  tolerance_m = 5.0
    [[obstacles]] type = "cylinder"  x = 25.0  y = 0.0  radius_m = 1.0
    [forest]    area = [x0, y0, x1, y1]  count = 40  ...   # a seeded, generated forest
    [swarm] [odometry] [radio] [flight]   # parameter overrides (the dataclasses' fields)

Every problem is raised as ``ConfigError("key.path: what is wrong, got VALUE")``; the CLI
prints it and exits with code 2.
"""

from __future__ import annotations

import dataclasses
import math
import random
import tomllib
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from swarmnet.core.flight import FlightParams
from swarmnet.core.geometry import contains
from swarmnet.core.mpc import PRESETS
from swarmnet.core.odometry import stream_seed
from swarmnet.core.params import OdometryParams, SwarmParams
from swarmnet.core.types import Box, Cylinder, Obstacle, Vec3
from swarmnet.core.validate import coerce
from swarmnet.errors import ConfigError
from swarmnet.faults import parse_faults, parse_lost_link, parse_supervision
from swarmnet.radio.params import RadioParams
from swarmnet.radio.schedule import parse_schedule
from swarmnet.scenario import FIDELITIES, MODES, Goal, Scenario

T = TypeVar("T")

MAX_UAVS = 500
"""More UAVs than this is taken as a typo (one process each would not fit a machine)."""

MAX_COORDINATE_M = 1e5
STREAM_SPAWN = 2
STREAM_FOREST = 3

_TOP_KEYS = {
    "name",
    "description",
    "figure",
    "mode",
    "seed",
    "duration_s",
    "fidelity",
    "uav_radius_m",
    "altitude",
    "groups",
    "goal",
    "obstacles",
    "forest",
    "swarm",
    "odometry",
    "radio",
    "flight",
    "radio_schedule",
    "faults",
    "supervision",
    "lost_link",
}


def load_scenario(
    path: str | Path,
    *,
    seed: int | None = None,
    uavs: int | None = None,
    duration_s: float | None = None,
    fidelity: str | None = None,
    overrides: Sequence[str] = (),
) -> Scenario:
    """Read, override and validate a scenario file; draw its spawn positions and forest."""
    path = Path(path)
    table = read_toml(path)
    for item in overrides:
        apply_override(table, item)
    if seed is not None:
        table["seed"] = seed
    if duration_s is not None:
        table["duration_s"] = duration_s
    if fidelity is not None:
        table["fidelity"] = fidelity
    if uavs is not None:
        groups = table.get("groups")
        if isinstance(groups, list) and len(groups) > 1:
            raise ConfigError(
                f"--uavs: the scenario has {len(groups)} groups; set groups counts in the file"
            )
        if isinstance(groups, list) and groups and isinstance(groups[0], dict):
            groups[0]["count"] = uavs
            groups[0].pop("positions", None)
    return build_scenario(table, name=path.stem, source=path)


def read_toml(path: Path) -> dict[str, Any]:
    """The file's TOML table; a missing, unreadable, empty or malformed file is a ConfigError."""
    if not path.exists():
        raise ConfigError(f"{path}: no such file")
    if path.is_dir():
        raise ConfigError(f"{path}: is a directory, expected a scenario .toml file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from None
    if not text.strip():
        raise ConfigError(f"{path}: the file is empty")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None


def apply_override(table: dict[str, Any], item: str) -> None:
    """Apply one ``--set KEY=VALUE``: a dotted key, a TOML value (bare words are strings).

    Numbers index arrays of tables (``groups.0.count``).
    """
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(f"--set: expected KEY=VALUE, got {item!r}")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    node: Any = table
    parts = key.split(".")
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            # Arrays of tables are indexed by number: --set groups.0.count=9
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(f"--set {key}: {where}: no entry {part!r} (has {len(node)})")
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                node = node.setdefault(part, {})
        else:
            raise ConfigError(f"--set {key}: {'.'.join(parts[:i])} is not a table")


def build_scenario(
    table: Mapping[str, Any], *, name: str = "scenario", source: Path | None = None
) -> Scenario:
    """Validate a parsed scenario table and resolve it into a ``Scenario``."""
    unknown = sorted(set(table) - _TOP_KEYS)
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key (known: {', '.join(sorted(_TOP_KEYS))})")
    name = _str(table, "name", name)
    mode = _choice(table, "mode", "3d", MODES)
    seed = _int(table, "seed", 1, lo=0, hi=2**31 - 1)
    duration_s = _number(table, "duration_s", 60.0, lo=0.0, hi=1e6, strict_lo=True)
    fidelity = _choice(table, "fidelity", "kinematic", FIDELITIES)
    uav_radius = _number(table, "uav_radius_m", 0.35, lo=0.0, hi=10.0, strict_lo=True)

    swarm = build_params(SwarmParams, table.get("swarm", {}), "swarm")
    odometry = build_params(OdometryParams, table.get("odometry", {}), "odometry")
    radio = build_params(RadioParams, table.get("radio", {}), "radio")
    flight = build_params(FlightParams, table.get("flight", {}), "flight")

    if fidelity == "multirotor" and "braking_mps2" not in table.get("swarm", {}):
        # A real multirotor cannot stop at once: look ahead by the braking its tracker
        # allows, with half the preset's acceleration limit to leave margin for its lag.
        horizontal, _vertical = PRESETS[flight.preset]
        swarm = dataclasses.replace(swarm, braking_mps2=horizontal.a_max / 2)
    altitude = _altitude(table.get("altitude", {}), mode)
    obstacles = tuple(_obstacles(table.get("obstacles", []))) + tuple(
        _forest(table["forest"], table, seed) if "forest" in table else ()
    )
    goal = _goal(table["goal"], obstacles, altitude, uav_radius) if "goal" in table else None
    ids, positions, groups = _groups(table.get("groups"), seed, altitude, obstacles, uav_radius)
    schedule = parse_schedule(table.get("radio_schedule", []), radio, ids)
    faults = parse_faults(table.get("faults", []), ids)
    supervision = parse_supervision(table.get("supervision", {}))
    lost_link = parse_lost_link(table.get("lost_link", {}))
    return Scenario(
        name=name,
        mode=mode,
        seed=seed,
        duration_s=duration_s,
        fidelity=fidelity,
        uav_radius_m=uav_radius,
        altitude=altitude,
        uav_ids=ids,
        initial_positions=positions,
        groups=groups,
        goal=goal,
        obstacles=obstacles,
        swarm=swarm,
        odometry=odometry,
        radio=radio,
        flight=flight,
        description=_str(table, "description", ""),
        figure=str(table.get("figure", "")),
        source=source,
        schedule=schedule,
        faults=faults,
        supervision=supervision,
        lost_link=lost_link,
        raw=dict(table),
    )


# --- parameters: frozen dataclasses from tables ------------------------------------------


def build_params(cls: type[T], table: object, path: str) -> T:
    """Build parameter dataclass ``cls`` from a TOML table, checking keys and types.

    The dataclass's own ``__post_init__`` checks ranges and raises ``ValueError("field: ...")``;
    we prefix the key path so the message reads ``swarm.separation.distance_m: ...``.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path}: must be a table, got {table!r}")
    assert dataclasses.is_dataclass(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{path}.{unknown[0]}: unknown key (known: {', '.join(sorted(fields)) or 'none'})"
        )
    values: dict[str, Any] = {}
    for key, value in table.items():
        values[key] = _convert(value, hints[key], f"{path}.{key}")
    try:
        return cls(**values)
    except ValueError as exc:
        raise ConfigError(f"{path}.{exc}" if ":" in str(exc) else f"{path}: {exc}") from None
    except TypeError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _convert(value: object, hint: Any, path: str) -> Any:
    try:
        return coerce(value, hint, path, build=_build_section)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None


def _build_section(cls: type, value: object, path: str) -> Any:
    # ``coerce`` speaks ValueError (it is core); turned back into ConfigError by ``_convert``.
    try:
        return build_params(cls, value, path)
    except ConfigError as exc:
        raise ValueError(str(exc)) from None


# --- scalar helpers ------------------------------------------------------------------------


def _str(table: Mapping[str, Any], key: str, default: str) -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        raise ConfigError(f"{key}: must be a string, got {value!r}")
    return value


def _choice(table: Mapping[str, Any], key: str, default: str, allowed: tuple[str, ...]) -> str:
    value = table.get(key, default)
    if value not in allowed:
        raise ConfigError(f"{key}: must be one of {', '.join(allowed)}, got {value!r}")
    return str(value)


def _int(table: Mapping[str, Any], key: str, default: int, *, lo: int, hi: int) -> int:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{key}: must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ConfigError(f"{key}: must be in [{lo}, {hi}], got {value}")
    return value


def _number(
    table: Mapping[str, Any],
    key: str,
    default: float,
    *,
    lo: float,
    hi: float,
    strict_lo: bool = False,
    path: str | None = None,
) -> float:
    name = path or key
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"{name}: must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ConfigError(f"{name}: must be a finite number, got {value}")
    if value < lo or (strict_lo and value == lo) or value > hi:
        bound = f"> {lo}" if strict_lo else f">= {lo}"
        raise ConfigError(f"{name}: must be {bound} and <= {hi}, got {value}")
    return value


def _vec3(value: object, path: str) -> Vec3:
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(f"{path}: must be an array [x, y, z], got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{path}[{i}]: must be a finite number, got {v!r}")
        if abs(v) > MAX_COORDINATE_M:
            raise ConfigError(f"{path}[{i}]: must be within ±{MAX_COORDINATE_M:g} m, got {v}")
        out.append(float(v))
    return (out[0], out[1], out[2])


def _table(value: object, path: str, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path}: must be a table, got {value!r}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ConfigError(f"{path}.{unknown[0]}: unknown key (known: {', '.join(sorted(allowed))})")
    return value


# --- world ---------------------------------------------------------------------------------


def _altitude(value: object, mode: str) -> tuple[float, float]:
    t = _table(value, "altitude", {"min_m", "max_m"})
    lo = _number(t, "min_m", 5.0, lo=0.0, hi=1e4, path="altitude.min_m")
    hi = _number(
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


def _obstacles(value: object) -> list[Obstacle]:
    if not isinstance(value, list):
        raise ConfigError(f"obstacles: must be an array of tables, got {value!r}")
    out: list[Obstacle] = []
    for i, item in enumerate(value):
        path = f"obstacles[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{path}: must be a table, got {item!r}")
        kind = item.get("type")
        if kind == "cylinder":
            t = _table(item, path, {"type", "x", "y", "radius_m", "z_min_m", "z_max_m"})
            xy = _vec3([t.get("x"), t.get("y"), 0.0], path)
            radius = _number(
                t, "radius_m", 1.0, lo=0.0, hi=1e3, strict_lo=True, path=f"{path}.radius_m"
            )
            z_min = _number(t, "z_min_m", 0.0, lo=-1e4, hi=1e4, path=f"{path}.z_min_m")
            z_max = _number(t, "z_max_m", 30.0, lo=-1e4, hi=1e4, path=f"{path}.z_max_m")
            if z_max <= z_min:
                raise ConfigError(f"{path}.z_max_m: must be > z_min_m ({z_min}), got {z_max}")
            out.append(Cylinder(xy[0], xy[1], radius, z_min, z_max))
        elif kind == "box":
            t = _table(item, path, {"type", "center", "size"})
            center = _vec3(t.get("center"), f"{path}.center")
            size = _vec3(t.get("size"), f"{path}.size")
            if min(size) <= 0:
                raise ConfigError(f"{path}.size: every side must be > 0 m, got {list(size)}")
            out.append(Box(center, size))
        else:
            raise ConfigError(f'{path}.type: must be "cylinder" or "box", got {kind!r}')
    return out


def _forest(value: object, table: Mapping[str, Any], seed: int) -> list[Obstacle]:
    """A seeded forest: trees placed at random with a minimum trunk-to-trunk gap.

    The layout has its own ``layout_seed`` (default 0), not the scenario seed, so every seed
    of a scenario flies through the same forest, as the thesis's runs do.
    """
    keys = {"area", "count", "radius_m", "min_gap_m", "clear_m", "layout_seed", "height_m"}
    t = _table(value, "forest", keys)
    area = t.get("area")
    if not isinstance(area, list) or len(area) != 4:
        raise ConfigError(f"forest.area: must be [x_min, y_min, x_max, y_max], got {area!r}")
    x0, y0, x1, y1 = (_number({"v": a}, "v", 0, lo=-1e5, hi=1e5, path="forest.area") for a in area)
    if x1 <= x0 or y1 <= y0:
        raise ConfigError(f"forest.area: must have x_max > x_min and y_max > y_min, got {area}")
    count = _int(t, "count", 20, lo=0, hi=10_000)
    radii = t.get("radius_m", [0.3, 0.6])
    if (
        not isinstance(radii, list)
        or len(radii) != 2
        or not all(isinstance(r, int | float) and not isinstance(r, bool) for r in radii)
        or not 0 < radii[0] <= radii[1]
    ):
        raise ConfigError(f"forest.radius_m: must be [min, max] with 0 < min <= max, got {radii!r}")
    gap = _number(t, "min_gap_m", 4.0, lo=0.0, hi=1e3, path="forest.min_gap_m")
    clear = _number(t, "clear_m", 6.0, lo=0.0, hi=1e4, path="forest.clear_m")
    height = _number(t, "height_m", 30.0, lo=0.0, hi=1e4, strict_lo=True, path="forest.height_m")
    layout_seed = _int(t, "layout_seed", 0, lo=0, hi=2**31 - 1)
    keep_clear: list[tuple[float, float]] = []
    for i, g in enumerate(table.get("groups") or []):
        if isinstance(g, Mapping) and "center" in g:
            c = _vec3(g["center"], f"groups[{i}].center")
            keep_clear.append((c[0], c[1]))
    goal = table.get("goal")
    if isinstance(goal, Mapping) and "position" in goal:
        c = _vec3(goal["position"], "goal.position")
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


def _goal(
    value: object, obstacles: Sequence[Obstacle], altitude: tuple[float, float], radius: float
) -> Goal:
    t = _table(value, "goal", {"position", "tolerance_m"})
    position = _vec3(t.get("position"), "goal.position")
    tolerance = _number(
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


def _groups(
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
        t = _table(item, path, {"count", "center", "spread_m", "min_spacing_m", "positions"})
        if "positions" in t:
            raw = t["positions"]
            if not isinstance(raw, list) or not raw:
                raise ConfigError(f"{path}.positions: must be a non-empty array, got {raw!r}")
            spawn = [_vec3(p, f"{path}.positions[{i}]") for i, p in enumerate(raw)]
        else:
            count = t.get("count")
            if isinstance(count, bool) or not isinstance(count, int):
                raise ConfigError(f"{path}.count: must be an integer, got {count!r}")
            if count < 1:
                raise ConfigError(f"{path}.count: must be at least 1 UAV, got {count}")
            if len(ids) + count > MAX_UAVS:
                raise ConfigError(f"{path}.count: at most {MAX_UAVS} UAVs in all, got {count}")
            center = _vec3(t.get("center", [0.0, 0.0, altitude[0]]), f"{path}.center")
            spread = _number(t, "spread_m", 5.0, lo=0.0, hi=1e4, path=f"{path}.spread_m")
            spacing = _number(t, "min_spacing_m", 1.5, lo=0.0, hi=1e3, path=f"{path}.min_spacing_m")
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
