"""The crash-safe MCAP writer of a run (``RunRecorder``) and the JSON it writes.

Crash safety: messages go into zstd chunks and the recorder closes a chunk and flushes the file
at least every ``flush_interval_s`` of simulated time or ``flush_messages`` messages, always at a
loop boundary. A process killed without ``close()`` leaves a file without summary or footer (and
possibly a torn last chunk); ``swarmnet.record.reader.read_run`` reads every chunk whose CRC
checks and stops there.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from swarmnet.core.types import Cylinder, Vec3
from swarmnet.live.tee import LiveSink, NullFile, TeeWriter
from swarmnet.radio_graph import TOPIC_RADIO, RadioGraph
from swarmnet.record.fast_add import MessageAdder
from swarmnet.record.schema import (
    FRAME_ID,
    RECORD_FORMAT,
    SCHEMAS,
    SIM_EPOCH_NS,
    TIME_BASES,
    TOPIC_EVENTS,
    TOPIC_NEIGHBOURS,
    TOPIC_RADIO_STATS,
    TOPIC_SCENARIO,
    TOPIC_SCENE,
    TOPIC_STATES,
    UavSample,
)
from swarmnet.scenario import obstacles_from_meta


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


def _ints(values: Sequence[int]) -> str:
    return ",".join(map(str, map(int, values)))


def _neighbours_json(
    loop: int,
    t: float,
    neighbours: Mapping[int, Sequence[int]],
    heard: Mapping[int, Sequence[int]] | None,
) -> bytes:
    """The ``/swarm/neighbours`` message, formatted as json.dumps would write it (~3x cheaper
    than building the dicts; ``t`` is finite, ``_time_ns`` checked it)."""
    parts = []
    for uav in sorted(neighbours):
        ids = neighbours[uav]
        entry = f'{{"id":{int(uav)},"ids":[{_ints(ids)}],"count":{len(ids)}'
        if heard is not None:
            entry += f',"heard":[{_ints(heard.get(uav, ()))}]'
        parts.append(entry + "}")
    return f'{{"loop":{int(loop)},"t":{json.dumps(t)},"neighbours":[{",".join(parts)}]}}'.encode()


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
    chosen (``TIME_BASES``): both go into the ``swarmnet`` metadata record. ``live`` streams
    every channel and message to a live view as well (``swarmnet.live``); with ``path=None``
    nothing is written to disk and only ``live`` sees the run.
    """

    def __init__(
        self,
        path: Path | None,
        meta: Mapping[str, Any],
        *,
        flush_interval_s: float = 1.0,
        flush_messages: int = 1000,
        uav_poses: bool = True,
        epoch_ns: int = SIM_EPOCH_NS,
        time_base: str = "sim",
        live: LiveSink | None = None,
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

        if path is None:
            self._file: IO[bytes] = NullFile()  # type: ignore[assignment]
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("wb")
        try:
            # Chunks are closed by our own flush policy; the size cap only guards huge swarms.
            writer = Writer(
                self._file, chunk_size=4 * 1024 * 1024, compression=CompressionType.ZSTD
            )
            self._writer: Writer | TeeWriter = writer if live is None else TeeWriter(writer, live)
            self._add = MessageAdder(self._writer).add  # add_message's effect, cheaper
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
            self._ch_radio_stats = self._channel(TOPIC_RADIO_STATS, "swarmnet.RadioStats")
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
        heard: Mapping[int, Sequence[int]] | None = None,
    ) -> None:
        """Record one swarming loop: every UAV's sample and every neighbour set, and (when
        known) whom each UAV heard this loop, for the radio graph."""
        self._check_open()
        ns = self._epoch_ns + _time_ns(t)
        add = self._add
        add(self._ch_states, ns, _states_json(loop, t, samples), ns, loop)
        add(self._ch_neighbours, ns, _neighbours_json(loop, t, neighbours, heard), ns, loop)
        known = {s.uav_id: s.position for s in samples if all(map(math.isfinite, s.position))}
        add(self._ch_radio, ns, self._graph.loop(ns, known, neighbours, heard), ns, loop)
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

    def radio_stats(self, t: float, counters: Mapping[str, int]) -> None:
        """Record the radio's counters (totals since the start) at simulated time ``t``."""
        self._check_open()
        ns = self._epoch_ns + _time_ns(t)
        data = _dumps({"t": t, "counters": {k: int(v) for k, v in sorted(counters.items())}})
        self._writer.add_message(self._ch_radio_stats, ns, data, ns)
        self._pending += 1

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
