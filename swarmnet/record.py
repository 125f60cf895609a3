"""MCAP recording of a run: a crash-safe writer and a truncation-tolerant reader.

One run is one ``run.mcap``. Every message is JSON with a JSON-schema (``message_encoding="json"``,
schema encoding ``"jsonschema"``) because that is what Foxglove decodes and plots without plugins
(DESIGN §5). Log and publish times are ``epoch_ns`` plus the simulated time in nanoseconds: a
realtime ``swarm run`` passes the Unix time of its start, so the recording lines up with logs;
``swarm sim`` and lockstep runs use the fixed ``SIM_EPOCH_NS`` (2000-01-01T00:00:00Z), so the
same run still gives a byte-identical file.

Topics (full schemas in ``docs/formats.md``, "Recording (MCAP)"):

``/swarm/scenario``    one message at t = 0: the scenario description (also stored as metadata)
``/swarm/states``      one message per loop: true position, velocity and odometry of every UAV
``/swarm/neighbours``  one message per loop: each UAV's neighbour set
``/swarm/events``      collisions, joins, losses, rejected messages, ...
``/swarm/scene``       one ``foxglove.SceneUpdate`` at t = 0: obstacles and goal for the 3D panel
``/swarm/radio``       ``foxglove.SceneUpdate`` per loop: the radio graph (``swarmnet.radio_graph``)
``/uav/<id>/pose``     ``foxglove.PoseInFrame`` per UAV and loop, heading along the velocity

Crash safety: messages go into zstd chunks and the recorder closes a chunk and flushes the file
at least every ``flush_interval_s`` of simulated time or ``flush_messages`` messages, always at a
loop boundary. A process killed without ``close()`` leaves a file without summary or footer (and
possibly a torn last chunk); ``read_run`` reads every chunk whose CRC checks and stops there.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.records import Channel, Chunk, McapRecord, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from swarmnet.core.types import Box, Cylinder, Obstacle, Vec3
from swarmnet.errors import CodecError, ConfigError
from swarmnet.radio_graph import TOPIC_RADIO, RadioGraph

RECORD_FORMAT = "2"
"""Bumped when a topic or a field changes meaning; stored in the ``swarmnet`` metadata record.
2: log/publish times are ``epoch_ns`` + simulated time (1: simulated time from 0)."""

SIM_EPOCH_NS = 946_684_800 * 1_000_000_000
"""Time zero of a run without a wall-clock start (``swarm sim``, lockstep): 2000-01-01T00:00:00Z.
A fixed epoch keeps such recordings byte-identical while viewers show a sensible date."""
TIME_BASES = ("sim", "lockstep", "realtime")

TOPIC_SCENARIO = "/swarm/scenario"
TOPIC_STATES = "/swarm/states"
TOPIC_NEIGHBOURS = "/swarm/neighbours"
TOPIC_EVENTS = "/swarm/events"
TOPIC_SCENE = "/swarm/scene"
FRAME_ID = "world"

_MAGIC = b"\x89MCAP0\r\n"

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
    # Foxglove recognises these two by schema name; the schemas list the fields we write.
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
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate",
        "type": "object",
        "properties": {
            "deletions": {"type": "array"},
            "entities": {"type": "array", "items": {"type": "object"}},
        },
    },
}


# --- samples and scenario helpers ---------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class UavSample:
    """One UAV's state at one loop, as recorded."""

    uav_id: int
    position: Vec3  # true position, m
    velocity: Vec3  # true velocity, m/s
    odom_position: Vec3  # what the UAV believed (noisy odometry), m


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


# --- writer -------------------------------------------------------------------------------------


def _time_ns(t: float) -> int:
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f"simulated time must be finite and >= 0 s, got {t!r}")
    return round(t * 1e9)


def _finite_or_none(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, recursively (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite_or_none(v) for v in value]
    return value


def _dumps(obj: Any) -> bytes:
    try:
        text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    except ValueError:
        # Rare path (a diverged state): the fast path above costs nothing when all is finite.
        text = json.dumps(_finite_or_none(obj), separators=(",", ":"), allow_nan=False)
    return text.encode()


def _vec(v: Vec3) -> dict[str, float]:
    return {"x": v[0], "y": v[1], "z": v[2]}


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _heading_quaternion(velocity: Vec3) -> dict[str, float]:
    """Yaw-only orientation along the horizontal velocity, so Foxglove's pose arrow shows it."""
    vx, vy = velocity[0], velocity[1]
    if not (math.isfinite(vx) and math.isfinite(vy)) or vx * vx + vy * vy < 1e-12:
        return {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
    half = 0.5 * math.atan2(vy, vx)
    return {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}


def _scene_update(meta: Mapping[str, Any], stamp_ns: int) -> dict[str, Any]:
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
                    "pose": {"position": _vec(ob.center), "orientation": identity},
                    "size": _vec(ob.size),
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


# The per-loop messages are formatted from templates: ~5x cheaper than building dicts for
# json.dumps (measured: ~100 -> ~20 us per 9-UAV loop). ``%r`` of a Python float is exactly what
# json.dumps writes; values are passed through float() first so numpy scalars format the same.
# Non-finite values take the slow json.dumps path, which writes them as null.
_UAV_FMT = (
    '{"id":%d,"position":{"x":%r,"y":%r,"z":%r},"velocity":{"x":%r,"y":%r,"z":%r},'
    '"odom_position":{"x":%r,"y":%r,"z":%r}}'
)
_POSE_FMT = (
    '{"timestamp":{"sec":%d,"nsec":%d},"frame_id":"' + FRAME_ID + '",'
    '"pose":{"position":{"x":%r,"y":%r,"z":%r},"orientation":{"x":0.0,"y":0.0,"z":%r,"w":%r}}}'
)


def _sample_values(s: UavSample) -> tuple[float, ...]:
    p, v, o = s.position, s.velocity, s.odom_position
    return tuple(map(float, (p[0], p[1], p[2], v[0], v[1], v[2], o[0], o[1], o[2])))


def _states_json(loop: int, t: float, samples: Sequence[UavSample]) -> bytes:
    parts = []
    for s in samples:
        values = _sample_values(s)
        if not all(map(math.isfinite, values)):
            return _dumps(
                {
                    "loop": loop,
                    "t": t,
                    "uavs": [
                        {
                            "id": int(u.uav_id),
                            "position": _vec(u.position),
                            "velocity": _vec(u.velocity),
                            "odom_position": _vec(u.odom_position),
                        }
                        for u in samples
                    ],
                }
            )
        parts.append(_UAV_FMT % (s.uav_id, *values))
    return f'{{"loop":{int(loop)},"t":{float(t)!r},"uavs":[{",".join(parts)}]}}'.encode()


def _pose_json(sec: int, nsec: int, s: UavSample) -> bytes:
    x, y, z = (float(c) for c in s.position)
    q = _heading_quaternion(s.velocity)
    if math.isfinite(x) and math.isfinite(y) and math.isfinite(z):
        return (_POSE_FMT % (sec, nsec, x, y, z, q["z"], q["w"])).encode()
    pose = {
        "timestamp": {"sec": sec, "nsec": nsec},
        "frame_id": FRAME_ID,
        "pose": {"position": _vec(s.position), "orientation": q},
    }
    return _dumps(pose)


class RunRecorder:
    """Writes one run to an MCAP file; use as a context manager or call ``close()``.

    ``meta`` is the JSON-serialisable scenario description (keys in ``docs/formats.md``).
    ``uav_poses`` adds the per-UAV ``/uav/<id>/pose`` topics for Foxglove's 3D and plot panels.
    ``epoch_ns`` is the Unix time (ns) of simulated time 0 and ``time_base`` how it was
    chosen (``TIME_BASES``): both go into the ``swarmnet`` metadata record.
    """

    def __init__(
        self,
        path: Path,
        meta: Mapping[str, Any],
        *,
        flush_interval_s: float = 1.0,
        flush_messages: int = 1000,
        uav_poses: bool = True,
        epoch_ns: int = SIM_EPOCH_NS,
        time_base: str = "sim",
    ) -> None:
        if not flush_interval_s > 0 or flush_messages < 1:
            raise ValueError("flush_interval_s must be > 0 and flush_messages >= 1")
        if epoch_ns < 0 or time_base not in TIME_BASES:
            raise ValueError(f"need epoch_ns >= 0 and time_base in {TIME_BASES}")
        self._epoch_ns = int(epoch_ns)
        self._time_base = time_base
        try:
            meta_json = json.dumps(dict(meta), sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"RunRecorder meta must be JSON-serialisable: {exc}") from exc
        self._meta: dict[str, Any] = json.loads(meta_json)
        self._flush_interval_s = flush_interval_s
        self._flush_messages = flush_messages
        self._uav_poses = uav_poses
        self._closed = False

        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = path.open("wb")
        try:
            # Chunks are closed by our own flush policy; the size cap only guards huge swarms.
            self._writer = Writer(
                self._file, chunk_size=4 * 1024 * 1024, compression=CompressionType.ZSTD
            )
            self._writer.start(profile="", library=f"swarmnet record format {RECORD_FORMAT}")
            self._write_metadata(meta_json)
            self._schema_ids = {
                name: self._writer.register_schema(
                    name=name, encoding="jsonschema", data=json.dumps(schema).encode()
                )
                for name, schema in SCHEMAS.items()
            }
            self._ch_scenario = self._channel(TOPIC_SCENARIO, "swarmnet.Scenario")
            self._ch_states = self._channel(TOPIC_STATES, "swarmnet.SwarmStates")
            self._ch_neighbours = self._channel(TOPIC_NEIGHBOURS, "swarmnet.Neighbours")
            self._ch_events = self._channel(TOPIC_EVENTS, "swarmnet.Event")
            self._ch_scene = self._channel(TOPIC_SCENE, "foxglove.SceneUpdate")
            self._ch_radio = self._channel(TOPIC_RADIO, "foxglove.SceneUpdate")
            self._graph = RadioGraph()
            self._ch_poses: dict[int, int] = {}
            t0 = self._epoch_ns
            self._writer.add_message(self._ch_scenario, t0, meta_json.encode(), t0)
            scene = _dumps(_scene_update(self._meta, t0))
            self._writer.add_message(self._ch_scene, t0, scene, t0)
            # First flush at once: schemas, channels and scenario survive even an early crash.
            self._writer.flush()
        except BaseException:
            self._file.close()
            raise
        self._last_flush_t = 0.0
        self._pending = 0

    def _write_metadata(self, meta_json: str) -> None:
        self._writer.add_metadata(
            "swarmnet",
            {
                "record_format": RECORD_FORMAT,
                "time": self._time_base,
                "epoch_ns": str(self._epoch_ns),
            },
        )
        # Foxglove shows metadata as flat strings: the full JSON plus the scalar keys, readable.
        flat = {"json": meta_json}
        for key, value in self._meta.items():
            if key != "json" and (value is None or isinstance(value, str | int | float | bool)):
                flat[key] = str(value)
        self._writer.add_metadata("scenario", flat)

    def _channel(self, topic: str, schema: str) -> int:
        return int(self._writer.register_channel(topic, "json", self._schema_ids[schema]))

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("RunRecorder is closed")

    def loop(
        self,
        loop: int,
        t: float,
        samples: Sequence[UavSample],
        neighbours: Mapping[int, Sequence[int]],
    ) -> None:
        """Record one swarming loop: every UAV's sample and every neighbour set."""
        self._check_open()
        ns = self._epoch_ns + _time_ns(t)
        add = self._writer.add_message
        add(self._ch_states, ns, _states_json(loop, t, samples), ns, loop)
        nbrs = {
            "loop": loop,
            "t": t,
            "neighbours": [
                {"id": uav, "ids": list(neighbours[uav]), "count": len(neighbours[uav])}
                for uav in sorted(neighbours)
            ],
        }
        add(self._ch_neighbours, ns, _dumps(nbrs), ns, loop)
        known = {s.uav_id: s.position for s in samples if all(map(math.isfinite, s.position))}
        add(self._ch_radio, ns, self._graph.loop(ns, known, neighbours), ns, loop)
        self._pending += 3
        if self._uav_poses:
            sec, nsec = divmod(ns, 1_000_000_000)
            for s in samples:
                channel = self._ch_poses.get(s.uav_id)
                if channel is None:
                    channel = self._ch_poses[s.uav_id] = self._channel(
                        f"/uav/{s.uav_id}/pose", "foxglove.PoseInFrame"
                    )
                add(channel, ns, _pose_json(sec, nsec, s), ns, loop)
            self._pending += len(samples)
        # Flush only here, after a whole loop, so every chunk on disk holds complete loops.
        if (
            t - self._last_flush_t >= self._flush_interval_s
            or self._pending >= self._flush_messages
        ):
            self._writer.flush()
            self._last_flush_t = t
            self._pending = 0

    def event(self, t: float, kind: str, uav_id: int | None, detail: str) -> None:
        """Record an event (``collision``, ``joined``, ``lost``, ``rejected``, ...)."""
        self._check_open()
        ns = self._epoch_ns + _time_ns(t)
        data = _dumps({"t": t, "kind": kind, "uav_id": uav_id, "detail": detail})
        self._writer.add_message(self._ch_events, ns, data, ns)
        self._pending += 1
        if kind == "radio":
            self._graph.event(detail)

    def close(self) -> None:
        """Write the last chunk, summary and footer, and close the file; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # Also on an exception: a finished file is easier to inspect than a torn one.
        self.close()


# --- reader -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunData:
    """A recorded run as arrays; UAVs are indexed in the order of ``uav_ids``."""

    meta: dict[str, Any]
    loops: np.ndarray  # (T,) int
    t: np.ndarray  # (T,) float, s
    uav_ids: tuple[int, ...]
    positions: np.ndarray  # (T, N, 3), NaN where a UAV had no sample that loop
    velocities: np.ndarray  # (T, N, 3)
    odom_positions: np.ndarray  # (T, N, 3)
    neighbours: list[dict[int, tuple[int, ...]]]  # one per loop
    events: list[dict[str, Any]]


def _good_records(path: Path) -> Iterator[McapRecord]:
    """Every record up to the first one a crash tore; chunks are opened and CRC-checked."""
    with path.open("rb") as f:
        if f.read(len(_MAGIC)) != _MAGIC:
            raise ConfigError(f"{path}: not an MCAP file (bad magic)")
        records = StreamReader(f, skip_magic=True, emit_chunks=True).records
        while True:
            # A torn tail makes struct, utf-8, zstd or lz4 fail each in its own way, so any
            # exception while decoding means "the good part of the file ends here".
            try:
                record = next(records)
                inner = (
                    breakup_chunk(record, validate_crc=True)
                    if isinstance(record, Chunk)
                    else [record]
                )
            except StopIteration:
                return
            except Exception:
                return
            yield from inner


def _vec_from(obj: Mapping[str, Any] | None) -> tuple[float, float, float]:
    """A recorded ``{x, y, z}`` as floats; null (a non-finite value) or absence reads as NaN."""
    if not obj:
        return (math.nan, math.nan, math.nan)
    x, y, z = (math.nan if obj.get(k) is None else float(obj[k]) for k in "xyz")
    return (x, y, z)


def read_run(path: Path) -> RunData:
    """Read a run recorded by ``RunRecorder``, also one cut short by a crash or truncation.

    Raises ``ConfigError`` naming the path if it is missing or not MCAP, ``CodecError`` if a
    complete chunk holds a message that is not valid JSON.
    """
    if not path.is_file():
        raise ConfigError(f"{path}: no such recording (expected a run.mcap from --out)")
    topics: dict[int, str] = {}
    meta_from_metadata: dict[str, Any] | None = None
    meta_from_topic: dict[str, Any] | None = None
    states: list[dict[str, Any]] = []
    neighbour_msgs: dict[int, dict[int, tuple[int, ...]]] = {}
    events: list[dict[str, Any]] = []
    for record in _good_records(path):
        if isinstance(record, Channel):
            topics[record.id] = record.topic
        elif isinstance(record, Metadata) and record.name == "scenario":
            if "json" in record.metadata:
                meta_from_metadata = json.loads(record.metadata["json"])
        elif isinstance(record, Message):
            topic = topics.get(record.channel_id)
            if topic not in (TOPIC_STATES, TOPIC_NEIGHBOURS, TOPIC_EVENTS, TOPIC_SCENARIO):
                continue
            try:
                msg = json.loads(record.data)
            except ValueError as exc:
                raise CodecError(f"{path}: bad JSON on {topic} at {record.log_time} ns") from exc
            if topic == TOPIC_STATES:
                states.append(msg)
            elif topic == TOPIC_NEIGHBOURS:
                neighbour_msgs[int(msg["loop"])] = {
                    int(n["id"]): tuple(int(i) for i in n["ids"]) for n in msg["neighbours"]
                }
            elif topic == TOPIC_EVENTS:
                events.append(msg)
            else:
                meta_from_topic = msg
    meta = meta_from_metadata if meta_from_metadata is not None else (meta_from_topic or {})

    uav_ids = tuple(sorted({int(u["id"]) for s in states for u in s["uavs"]}))
    column = {uav: k for k, uav in enumerate(uav_ids)}
    n_loops, n_uavs = len(states), len(uav_ids)
    positions = np.full((n_loops, n_uavs, 3), np.nan)
    velocities = np.full((n_loops, n_uavs, 3), np.nan)
    odom = np.full((n_loops, n_uavs, 3), np.nan)
    for row, s in enumerate(states):
        for u in s["uavs"]:
            k = column[int(u["id"])]
            positions[row, k] = _vec_from(u.get("position"))
            velocities[row, k] = _vec_from(u.get("velocity"))
            odom[row, k] = _vec_from(u.get("odom_position"))
    loops = np.array([int(s["loop"]) for s in states], dtype=np.int64)
    return RunData(
        meta=meta,
        loops=loops,
        t=np.array([float(s["t"]) for s in states], dtype=np.float64),
        uav_ids=uav_ids,
        positions=positions,
        velocities=velocities,
        odom_positions=odom,
        neighbours=[neighbour_msgs.get(int(loop), {}) for loop in loops],
        events=events,
    )
