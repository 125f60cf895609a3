"""The recording's format: topics, time bases, JSON schemas and the per-UAV sample.

No ``mcap`` here. Every message is JSON with a JSON-schema (``message_encoding="json"``, schema
encoding ``"jsonschema"``) because that is what Foxglove decodes and plots without plugins
(DESIGN §5). Full schemas in ``docs/formats.md``, "Recording (MCAP)"; the writer is
``swarmnet.record.writer``, the reader ``swarmnet.record.reader``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from swarmnet.core.types import Vec3

__all__ = [
    "FRAME_ID",
    "RECORD_FORMAT",
    "SCHEMAS",
    "SIM_EPOCH_NS",
    "TIME_BASES",
    "POSE_TOPICS_MAX",
    "TOPIC_EVENTS",
    "TOPIC_NEIGHBOURS",
    "TOPIC_POSES",
    "TOPIC_RADIO_STATS",
    "TOPIC_SCENARIO",
    "TOPIC_SCENE",
    "TOPIC_STATES",
    "UavSample",
]
"""The format's names; ``swarmnet.record`` re-exports exactly these (listed once, here)."""

RECORD_FORMAT = "4"
"""Bumped when a topic or a field changes meaning; stored in the ``swarmnet`` metadata record.
4: a swarm of more than ``POSE_TOPICS_MAX`` UAVs has one ``/swarm/poses`` message a loop
instead of a ``/uav/<id>/pose`` topic per UAV; 3: ``/swarm/radio``'s line lists hold each UAV
once and their segments as ``indices`` (2: two points per segment, no indices); 2: log/publish
times are ``epoch_ns`` + simulated time (1: simulated time from 0). ``read_run`` reads them all
(it reads neither ``/swarm/radio`` nor the poses: ``/swarm/states`` has the positions)."""

POSE_TOPICS_MAX = 64
"""Up to this many UAVs each has its own ``/uav/<id>/pose`` topic (Foxglove's panels list and
plot a topic per UAV); a larger swarm gets one ``foxglove.PosesInFrame`` a loop on
``/swarm/poses`` (1000 topics were a thousand messages and index entries a loop, ~15 % of the
recording, and a topic list no one can use)."""

SIM_EPOCH_NS = 946_684_800 * 1_000_000_000
"""Time zero of a run without a wall-clock start (``swarm sim``, lockstep): 2000-01-01T00:00:00Z.
A fixed epoch keeps such recordings byte-identical while viewers show a sensible date."""
TIME_BASES = ("sim", "lockstep", "realtime")

TOPIC_SCENARIO = "/swarm/scenario"
TOPIC_STATES = "/swarm/states"
TOPIC_NEIGHBOURS = "/swarm/neighbours"
TOPIC_EVENTS = "/swarm/events"
TOPIC_SCENE = "/swarm/scene"
TOPIC_RADIO_STATS = "/swarm/radio_stats"
TOPIC_POSES = "/swarm/poses"
FRAME_ID = "world"

# --- JSON schemas -------------------------------------------------------------------------------

_VEC3_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
    "required": ["x", "y", "z"],
}
# Non-finite numbers cannot be JSON; a diverged simulation records them as null (read back: NaN).
_NULLABLE_VEC3_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {k: {"type": ["number", "null"]} for k in ("x", "y", "z")},
    "required": ["x", "y", "z"],
}
_TIME_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
    "required": ["sec", "nsec"],
}

SCHEMAS: dict[str, dict[str, Any]] = {
    "swarmnet.Scenario": {
        "title": "swarmnet.Scenario",
        "description": "Scenario description of the run (same JSON as the 'scenario' metadata).",
        "type": "object",
        "additionalProperties": True,
    },
    "swarmnet.SwarmStates": {
        "title": "swarmnet.SwarmStates",
        "description": "True state and believed (odometry) position of every UAV at one loop.",
        "type": "object",
        "properties": {
            "loop": {"type": "integer", "description": "swarming loop index"},
            "t": {"type": "number", "description": "simulated time, s"},
            "uavs": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "id": {"type": "integer"},
                        "position": {**_NULLABLE_VEC3_SCHEMA, "description": "true, m"},
                        "velocity": {**_NULLABLE_VEC3_SCHEMA, "description": "true, m/s"},
                        "odom_position": {**_NULLABLE_VEC3_SCHEMA, "description": "odometry, m"},
                    },
                    "required": ["id", "position", "velocity", "odom_position"],
                },
            },
        },
        "required": ["loop", "t", "uavs"],
    },
    "swarmnet.Neighbours": {
        "title": "swarmnet.Neighbours",
        "description": "Neighbour set N_i of every UAV at one loop (ids whose odometry arrived).",
        "type": "object",
        "properties": {
            "loop": {"type": "integer"},
            "t": {"type": "number", "description": "simulated time, s"},
            "neighbours": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "id": {"type": "integer"},
                        "ids": {"type": "array", "items": {"type": "integer"}},
                        "count": {"type": "integer"},
                        "heard": {
                            "type": "array",
                            "items": {"type": "integer"},
                            "description": "ids whose new odometry arrived this loop",
                        },
                    },
                    "required": ["id", "ids", "count"],
                },
            },
        },
        "required": ["loop", "t", "neighbours"],
    },
    "swarmnet.Event": {
        "title": "swarmnet.Event",
        "description": "Something that happened during the run: collision, joined, lost, ...",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "simulated time, s"},
            "kind": {"type": "string"},
            "uav_id": {"type": ["integer", "null"]},
            "detail": {"type": "string"},
        },
        "required": ["t", "kind", "uav_id", "detail"],
    },
    "swarmnet.RadioStats": {
        "title": "swarmnet.RadioStats",
        "description": "The radio's counters since the start (about once a second).",
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "simulated time, s"},
            "counters": {
                "type": "object",
                "additionalProperties": {"type": "integer"},
                "description": "sent, delivered, duplicated, dropped_<reason>, rejected",
            },
        },
        "required": ["t", "counters"],
    },
    # Foxglove recognises these by schema name; the schemas list the fields we write.
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame",
        "type": "object",
        "properties": {
            "timestamp": _TIME_SCHEMA,
            "frame_id": {"type": "string"},
            "pose": {
                "type": "object",
                "properties": {
                    "position": _NULLABLE_VEC3_SCHEMA,
                    "orientation": {
                        "type": "object",
                        "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")},
                    },
                },
            },
        },
    },
    "foxglove.PosesInFrame": {
        "title": "foxglove.PosesInFrame",
        "type": "object",
        "properties": {
            "timestamp": _TIME_SCHEMA,
            "frame_id": {"type": "string"},
            "poses": {
                "type": "array",
                "items": {
                    "type": "object",
                    "properties": {
                        "position": _VEC3_SCHEMA,
                        "orientation": {
                            "type": "object",
                            "properties": {k: {"type": "number"} for k in ("x", "y", "z", "w")},
                        },
                    },
                },
            },
        },
    },
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object"}},
        },
    },
}


@dataclass(frozen=True, slots=True)
class UavSample:
    """One UAV's state at one loop, as recorded."""

    uav_id: int
    position: Vec3  # true position, m
    velocity: Vec3  # true velocity, m/s
    odom_position: Vec3  # what the UAV believed (noisy odometry), m
