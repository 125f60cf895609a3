"""A fully resolved scenario: the world, the swarm, and every parameter, ready to run.

Built by ``swarmnet.config.load_scenario`` from a TOML file; everything random about the set-up
(spawn positions, generated forests) is already drawn here from the scenario's seeds, so a
``Scenario`` is plain data that every runner (``swarm sim``, ``swarm run``) reads the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from swarmnet.core.flight_params import FlightParams
from swarmnet.core.params import OdometryParams, SwarmParams
from swarmnet.core.types import Box, Cylinder, Obstacle, Vec3
from swarmnet.errors import ConfigError
from swarmnet.faults import FaultSpec, LostLinkParams, SupervisionParams
from swarmnet.radio.params import RadioParams
from swarmnet.radio.schedule import RadioEvent

MODES = ("planar", "3d")
FIDELITIES = ("kinematic", "multirotor")


@dataclass(frozen=True)
class Goal:
    """The common static motion goal; a UAV within ``tolerance_m`` of it has reached it."""

    position: Vec3
    tolerance_m: float = 5.0


@dataclass(frozen=True)
class Scenario:
    """A fully resolved scenario: world, swarm and every parameter (plain data)."""

    name: str
    mode: str
    seed: int
    duration_s: float
    fidelity: str
    uav_radius_m: float
    altitude: tuple[float, float]
    uav_ids: tuple[int, ...]
    initial_positions: tuple[Vec3, ...]
    groups: tuple[tuple[int, ...], ...]
    goal: Goal | None
    obstacles: tuple[Obstacle, ...]
    swarm: SwarmParams
    odometry: OdometryParams
    radio: RadioParams
    flight: FlightParams
    description: str = ""
    figure: str = ""
    source: Path | None = None
    schedule: tuple[RadioEvent, ...] = ()
    """Scheduled radio events (``[[radio_schedule]]``, ``swarmnet.radio.schedule``), in time
    order."""
    faults: tuple[FaultSpec, ...] = ()
    """Scheduled process faults (``[[faults]]``, ``swarmnet.faults``), in time order."""
    supervision: SupervisionParams = field(default_factory=SupervisionParams)
    """How dead services are restarted (``[supervision]``)."""
    lost_link: LostLinkParams = field(default_factory=LostLinkParams)
    """What a UAV does when it hears no radio (``[lost_link]``)."""
    raw: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    """The TOML table after overrides, kept so processes can be handed the same input."""

    @property
    def loops(self) -> int:
        """How many Algorithm-1 loops the run lasts."""
        return round(self.duration_s * self.swarm.loop_rate_hz)

    def subset(self, ids: tuple[int, ...]) -> Scenario:
        """The same scenario with only the UAVs ``ids`` (same ids, spawns and noise streams)."""
        keep = [i for i, uid in enumerate(self.uav_ids) if uid in ids]
        groups = tuple(g for g in (tuple(u for u in grp if u in ids) for grp in self.groups) if g)
        return replace(
            self,
            uav_ids=tuple(self.uav_ids[i] for i in keep),
            initial_positions=tuple(self.initial_positions[i] for i in keep),
            groups=groups,
        )

    def meta(self) -> dict[str, Any]:
        """JSON-serialisable description for recordings and plots (docs/formats.md)."""
        return {
            "name": self.name,
            "description": self.description,
            "figure": self.figure,
            "seed": self.seed,
            "uavs": len(self.uav_ids),
            "uav_ids": list(self.uav_ids),
            "groups": [list(g) for g in self.groups],
            "mode": self.mode,
            "fidelity": self.fidelity,
            "loop_rate": self.swarm.loop_rate_hz,
            "dt": self.swarm.loop_period_s,
            "duration_s": self.duration_s,
            "uav_radius": self.uav_radius_m,
            "separation_distance": self.swarm.separation.distance_m,
            "altitude": list(self.altitude),
            "goal": list(self.goal.position) if self.goal else None,
            "goal_tolerance": self.goal.tolerance_m if self.goal else None,
            "obstacles": [obstacle_to_meta(o) for o in self.obstacles],
            "radio_range": self.radio.range_m,
        }


def obstacle_to_meta(obstacle: Obstacle) -> dict[str, Any]:
    """The scenario-metadata form of an obstacle (what ``obstacles_from_meta`` reads back)."""
    if isinstance(obstacle, Cylinder):
        return {
            "type": "cylinder",
            "x": obstacle.x,
            "y": obstacle.y,
            "radius": obstacle.radius,
            "z_min": obstacle.z_min,
            "z_max": obstacle.z_max,
        }
    return {"type": "box", "center": list(obstacle.center), "size": list(obstacle.size)}


def obstacles_from_meta(meta: Mapping[str, Any]) -> list[Obstacle]:
    """The obstacles of a recorded scenario; ``ConfigError`` names the bad entry."""
    raw = meta.get("obstacles") or []
    if not isinstance(raw, list):
        raise ConfigError(f"scenario.obstacles: must be a list, got {raw!r}")
    obstacles: list[Obstacle] = []
    for i, item in enumerate(raw):
        try:
            kind = item["type"]
            if kind == "cylinder":
                obstacles.append(
                    Cylinder(
                        x=float(item["x"]),
                        y=float(item["y"]),
                        radius=float(item["radius"]),
                        z_min=float(item.get("z_min", 0.0)),
                        z_max=float(item.get("z_max", 30.0)),
                    )
                )
            elif kind == "box":
                c, s = item["center"], item["size"]
                obstacles.append(
                    Box(
                        center=(float(c[0]), float(c[1]), float(c[2])),
                        size=(float(s[0]), float(s[1]), float(s[2])),
                    )
                )
            else:
                raise ConfigError(f"scenario.obstacles[{i}].type: unknown obstacle {kind!r}")
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise ConfigError(f"scenario.obstacles[{i}]: malformed {item!r} ({exc})") from exc
    return obstacles
