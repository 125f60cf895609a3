"""The recording's ``/swarm/scene``: obstacles and goal as one Foxglove ``SceneUpdate``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from swarmnet.core.types import Cylinder
from swarmnet.record.loop_text import vec
from swarmnet.record.schema import FRAME_ID
from swarmnet.scenario import obstacles_from_meta


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def scene_update(meta: Mapping[str, Any], stamp_ns: int) -> dict[str, Any]:
    """Obstacles (grey) and goal (green) as one Foxglove scene entity that never expires."""
    identity = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    grey = {"r": 0.45, "g": 0.45, "b": 0.45, "a": 0.6}
    cylinders: list[dict[str, Any]] = []
    cubes: list[dict[str, Any]] = []
    spheres: list[dict[str, Any]] = []
    for ob in obstacles_from_meta(meta):
        if isinstance(ob, Cylinder):
            h = ob.z_max - ob.z_min
            pos = {"x": ob.x, "y": ob.y, "z": ob.z_min + h / 2}
            size = {"x": 2 * ob.radius, "y": 2 * ob.radius, "z": h}
            cylinders.append(
                {
                    "pose": {"position": pos, "orientation": identity},
                    "size": size,
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": grey,
                }
            )
        else:
            cubes.append(
                {
                    "pose": {"position": vec(ob.center), "orientation": identity},
                    "size": vec(ob.size),
                    "color": grey,
                }
            )
    goal = meta.get("goal")
    if isinstance(goal, list | tuple) and len(goal) >= 2:
        z = float(goal[2]) if len(goal) > 2 else 0.0
        d = 2 * float(meta.get("goal_tolerance") or 0.5)
        spheres.append(
            {
                "pose": {"position": {"x": goal[0], "y": goal[1], "z": z}, "orientation": identity},
                "size": {"x": d, "y": d, "z": d},
                "color": {"r": 0.1, "g": 0.7, "b": 0.2, "a": 0.5},
            }
        )
    entity = {
        "timestamp": _stamp(stamp_ns),
        "frame_id": FRAME_ID,
        "id": "world",
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
        "arrows": [],
        "cubes": cubes,
        "spheres": spheres,
        "cylinders": cylinders,
        "lines": [],
        "triangles": [],
        "texts": [],
        "models": [],
    }
    return {"deletions": [], "entities": [entity]}
