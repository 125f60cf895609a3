"""Check recorded/streamed JSON against Foxglove's own message definitions (foxglove-sdk).

``to_foxglove(schema_name, obj)`` builds the ``foxglove.messages`` object from a JSON message:
every key must be a field of Foxglove's schema (an unknown key is a ``TypeError``) and every
value of its type (a string for a number is a ``TypeError``), nested all the way down. This
is what the Foxglove app does when it decodes a JSON message by its schema name.
"""

from __future__ import annotations

from typing import Any

import foxglove.messages as fm

# field name -> message class, for every nested message field the scene/pose schemas use.
_NESTED: dict[str, Any] = {
    "timestamp": fm.Timestamp,
    "lifetime": fm.Duration,
    "pose": fm.Pose,
    "position": fm.Vector3,
    "orientation": fm.Quaternion,
    "size": fm.Vector3,
    "color": fm.Color,
}
_LISTS: dict[str, Any] = {
    "entities": fm.SceneEntity,
    "deletions": fm.SceneEntityDeletion,
    "metadata": fm.KeyValuePair,
    "arrows": fm.ArrowPrimitive,
    "cubes": fm.CubePrimitive,
    "spheres": fm.SpherePrimitive,
    "cylinders": fm.CylinderPrimitive,
    "lines": fm.LinePrimitive,
    "triangles": fm.TriangleListPrimitive,
    "texts": fm.TextPrimitive,
    "models": fm.ModelPrimitive,
    "points": fm.Point3,
    "colors": fm.Color,
    "poses": fm.Pose,
}

_LINE_TYPES = {
    0: fm.LinePrimitiveLineType.LineStrip,
    1: fm.LinePrimitiveLineType.LineLoop,
    2: fm.LinePrimitiveLineType.LineList,
}


def _build(cls: Any, obj: dict[str, Any]) -> Any:
    kwargs: dict[str, Any] = {}
    for key, value in obj.items():
        if key in _NESTED and isinstance(value, dict):
            kwargs[key] = _build(_NESTED[key], value)
        elif key in _LISTS and isinstance(value, list) and key != "indices":
            kwargs[key] = [_build(_LISTS[key], v) for v in value]
        elif cls is fm.LinePrimitive and key == "type":
            kwargs[key] = _LINE_TYPES[value]  # KeyError: not a Foxglove line type
        else:
            kwargs[key] = value
    return cls(**kwargs)


def to_foxglove(schema_name: str, obj: dict[str, Any]) -> Any:
    """The ``foxglove.messages`` object of JSON ``obj`` (``TypeError`` if it does not fit)."""
    if schema_name == "foxglove.SceneUpdate":
        return _build(fm.SceneUpdate, obj)
    if schema_name == "foxglove.PoseInFrame":
        return _build(fm.PoseInFrame, obj)
    if schema_name == "foxglove.PosesInFrame":
        return _build(fm.PosesInFrame, obj)
    raise KeyError(f"not a Foxglove schema this helper knows: {schema_name}")
