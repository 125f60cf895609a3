"""Scenario files (TOML) to ``Scenario`` objects: read, ``--set`` overrides, validation.

The format is described in ``swarmnet.config`` and, in full, docs/scenarios.md.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from swarmnet.config.clearance import with_default_clearance
from swarmnet.config.fields import read_choice, read_int, read_number, read_str
from swarmnet.config.params import build_params
from swarmnet.config.world import (
    generate_forest,
    parse_altitude,
    parse_goal,
    parse_obstacles,
    place_groups,
)
from swarmnet.core.flight_params import FlightParams
from swarmnet.core.mpc_params import PRESETS
from swarmnet.core.params import OdometryParams, SwarmParams
from swarmnet.errors import ConfigError
from swarmnet.faults import parse_faults, parse_lost_link, parse_supervision
from swarmnet.radio.params import RadioParams
from swarmnet.radio.schedule import parse_schedule
from swarmnet.scenario import FIDELITIES, MODES, Scenario

MULTIROTOR_RESPONSE_S = 0.25
"""``swarm.response_s`` for ``--fidelity multirotor``: the MPC tracker at 10 Hz starts braking
1-2 loops after a stop command, later when it was accelerating (its jerk limit must turn the
acceleration round first). Measured on the planar forest sweep at 30 UAVs (docs/benchmarks.md,
session 15): 0.2 s left a pair touching in 2 runs of 10, 0.3 s stalled the crowd in the forest."""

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
    name = read_str(table, "name", name)
    mode = read_choice(table, "mode", "3d", MODES)
    seed = read_int(table, "seed", 1, lo=0, hi=2**31 - 1)
    duration_s = read_number(table, "duration_s", 60.0, lo=0.0, hi=1e6, strict_lo=True)
    fidelity = read_choice(table, "fidelity", "kinematic", FIDELITIES)
    uav_radius = read_number(table, "uav_radius_m", 0.35, lo=0.0, hi=10.0, strict_lo=True)

    swarm = build_params(SwarmParams, table.get("swarm", {}), "swarm")
    odometry = build_params(OdometryParams, table.get("odometry", {}), "odometry")
    radio = build_params(RadioParams, table.get("radio", {}), "radio")
    flight = build_params(FlightParams, table.get("flight", {}), "flight")
    swarm = with_default_clearance(swarm, table.get("swarm", {}), uav_radius, odometry)

    if fidelity == "multirotor" and "braking_mps2" not in table.get("swarm", {}):
        # A real multirotor cannot stop at once: look ahead by the braking its tracker
        # allows, with half the preset's acceleration limit to leave margin for its lag.
        horizontal, _vertical = PRESETS[flight.preset]
        swarm = dataclasses.replace(swarm, braking_mps2=horizontal.a_max / 2)
    if fidelity == "multirotor" and "response_s" not in table.get("swarm", {}):
        swarm = dataclasses.replace(swarm, response_s=MULTIROTOR_RESPONSE_S)
    altitude = parse_altitude(table.get("altitude", {}), mode)
    obstacles = tuple(parse_obstacles(table.get("obstacles", []))) + tuple(
        generate_forest(table["forest"], table, seed) if "forest" in table else ()
    )
    goal = parse_goal(table["goal"], obstacles, altitude, uav_radius) if "goal" in table else None
    ids, positions, groups = place_groups(
        table.get("groups"), seed, altitude, obstacles, uav_radius
    )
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
        description=read_str(table, "description", ""),
        figure=str(table.get("figure", "")),
        source=source,
        schedule=schedule,
        faults=faults,
        supervision=supervision,
        lost_link=lost_link,
        raw=dict(table),
    )
