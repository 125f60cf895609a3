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

import numpy as np
from mcap.writer import CompressionType, Writer

from swarmnet.core.types import Vec3
from swarmnet.live.tee import LiveSink, NullFile, TeeWriter
from swarmnet.radio_graph import TOPIC_RADIO
from swarmnet.record.fast_add import MessageAdder
from swarmnet.record.graph_arrays import ArrayRadioGraph
from swarmnet.record.link_keys import IdLists, as_arrays, as_dicts
from swarmnet.record.loop_floats import loop_floats
from swarmnet.record.loop_text import (
    dumps,
    event_json,
    events_json,
    neighbours_head,
    neighbours_json,
    points,
    poses_array_json,
    poses_json,
    states_json,
)
from swarmnet.record.scene import scene_update
from swarmnet.record.schema import (
    POSE_TOPICS_MAX,
    RECORD_FORMAT,
    SCHEMAS,
    SIM_EPOCH_NS,
    TIME_BASES,
    TOPIC_EVENTS,
    TOPIC_NEIGHBOURS,
    TOPIC_POSES,
    TOPIC_RADIO_STATS,
    TOPIC_SCENARIO,
    TOPIC_SCENE,
    TOPIC_STATES,
    UavSample,
)
from swarmnet.record.unchanged import Unchanged
from swarmnet.record.zstd_level import use_level

COMPRESSIONS = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
"""The chunk compressions ``RunRecorder`` offers (zstd, the default: see docs/formats.md)."""


SMALL_SWARM = 24
"""Up to this many UAVs a loop's neighbour lists stay dicts (no arrays): numpy's per-call cost
(~40 calls a loop) outweighs the sets of pairs there (measured: 9 UAVs 505 -> ~300 us a loop)."""


def _time_ns(t: float) -> int:
    if not math.isfinite(t) or t < 0.0:
        raise ValueError(f"simulated time must be finite and >= 0 s, got {t!r}")
    return round(t * 1e9)


class RunRecorder:
    """Writes one run to an MCAP file; use as a context manager or call ``close()``.

    ``meta`` is the JSON-serialisable scenario description (keys in ``docs/formats.md``).
    ``uav_poses``: the poses for Foxglove's 3D panel. None (the default): a ``/uav/<id>/pose``
    topic per UAV for a swarm of at most ``POSE_TOPICS_MAX`` UAVs (``meta["uavs"]``, else the
    first loop's count), one ``/swarm/poses`` message a loop for a larger one; True: the
    topics at any size; False: no poses.
    ``epoch_ns`` is the Unix time (ns) of simulated time 0 and ``time_base`` how it was
    chosen (``TIME_BASES``): both go into the ``swarmnet`` metadata record. ``live`` streams
    every channel and message to a live view as well (``swarmnet.live``); with ``path=None``
    nothing is written to disk and only ``live`` sees the run. ``compression``: the chunks'
    (``COMPRESSIONS``; zstd by default).
    """

    def __init__(
        self,
        path: Path | None,
        meta: Mapping[str, Any],
        *,
        flush_interval_s: float = 1.0,
        flush_messages: int = 10_000,
        uav_poses: bool | None = None,
        epoch_ns: int = SIM_EPOCH_NS,
        time_base: str = "sim",
        live: LiveSink | None = None,
        compression: str = "zstd",
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {sorted(COMPRESSIONS)}: {compression!r}")
        if not flush_interval_s > 0 or flush_messages < 1:
            raise ValueError("flush_interval_s must be > 0 and flush_messages >= 1")
        if epoch_ns < 0 or time_base not in TIME_BASES:
            raise ValueError(f"need epoch_ns >= 0 and time_base in {TIME_BASES}")
        self._epoch_ns = int(epoch_ns)
        self._time_base = time_base
        if compression == "zstd":
            use_level()  # level 1, a compressor kept: half the cost (record.zstd_level)
        try:
            meta_json = json.dumps(dict(meta), sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"RunRecorder meta must be JSON-serialisable: {exc}") from exc
        self._meta: dict[str, Any] = json.loads(meta_json)
        self._flush_interval_s = flush_interval_s
        self._flush_messages = flush_messages
        self._uav_poses: bool | None = uav_poses  # None: decided at the first loop
        self._pose_array = False
        self._ch_pose_array = -1
        if uav_poses is None and isinstance(meta.get("uavs"), int):
            self._uav_poses = meta["uavs"] <= POSE_TOPICS_MAX
            self._pose_array = not self._uav_poses
        self._closed = False

        if path is None:
            self._file: IO[bytes] = NullFile()  # type: ignore[assignment]
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("wb")
        try:
            # Chunks are closed by our own flush policy; the size cap only guards huge swarms.
            writer = Writer(
                self._file, chunk_size=4 * 1024 * 1024, compression=COMPRESSIONS[compression]
            )
            self._writer: Writer | TeeWriter = writer if live is None else TeeWriter(writer, live)
            adder = MessageAdder(self._writer)  # add_message's effect, cheaper
            self._add, self._add_many, self._add_same = adder.add, adder.add_many, adder.add_same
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
            self._graph = ArrayRadioGraph()
            self._unchanged = Unchanged()
            self._neighbours_body = b""
            self._ch_poses: dict[int, int] = {}
            t0 = self._epoch_ns
            self._writer.add_message(self._ch_scenario, t0, meta_json.encode(), t0)
            scene = dumps(scene_update(self._meta, t0))
            self._writer.add_message(self._ch_scene, t0, scene, t0)
            # First flush at once: schemas, channels and scenario survive even an early crash.
            self._writer.flush()
        except BaseException:
            self._file.close()
            raise
        self._last_flush_t = 0.0
        self._pending = 0
        self._events_seen = 0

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
        values = np.array(
            [(*s.position, *s.velocity, *s.odom_position) for s in samples], dtype=np.float64
        ).reshape(-1, 9)
        self._write_loop(loop, t, [s.uav_id for s in samples], values, neighbours, heard)

    def loop_arrays(
        self,
        loop: int,
        t: float,
        ids: Sequence[int],
        values: np.ndarray,
        neighbours: IdLists,
        heard: IdLists | None = None,
    ) -> None:
        """``loop`` from arrays: ``values`` (N, 9) holds the true position, true velocity and
        odometry position of UAV ``ids[k]`` in row k (the order of ``/swarm/states``). The
        recorder keeps ``neighbours`` and ``heard`` until the next loop (to see whether they
        changed): pass new arrays each loop, do not change them in place."""
        self._write_loop(loop, t, ids, values, neighbours, heard)

    def _write_loop(
        self,
        loop: int,
        t: float,
        ids: Sequence[int],
        values: np.ndarray,
        neighbours: IdLists | Mapping[int, Sequence[int]],
        heard: IdLists | Mapping[int, Sequence[int]] | None,
    ) -> None:
        self._check_open()
        ns = self._epoch_ns + _time_ns(t)
        ids = [int(u) for u in ids]
        id_array = np.asarray(ids, np.int64)
        finite_all = bool(np.isfinite(values).all())
        if self._uav_poses is None:
            self._uav_poses = len(ids) <= POSE_TOPICS_MAX
            self._pose_array = not self._uav_poses
        posed = self._pose_array or bool(self._uav_poses)
        # Every float text of the loop in one call (the finite loop); else each message's own.
        floats = loop_floats(values, posed) if finite_all else None
        point = points(values[:, 0:3]) if floats is None else floats.point
        rest = None if floats is None else floats.rest
        heading = None if floats is None else floats.heading
        if finite_all and (len(ids) < 2 or bool((id_array[1:] > id_array[:-1]).all())):
            finite, known, point_of = np.arange(len(ids)), id_array, point  # the usual loop
        else:
            finite = np.flatnonzero(np.isfinite(values[:, 0:3]).all(axis=1))
            order = finite[np.argsort(id_array[finite], kind="stable")]
            known = id_array[order]
            point_of = [point[k] for k in order.tolist()]

        def positions() -> dict[int, Vec3]:
            rows = values[finite, 0:3].tolist()
            return {ids[k]: tuple(p) for k, p in zip(finite.tolist(), rows, strict=True)}

        small = len(ids) <= SMALL_SWARM
        same = self._unchanged.same("dicts" if small else "arrays", known, neighbours, heard)
        head = neighbours_head(loop, t)
        if same and not self._graph.has_events:
            # The lists of the loop before: their text (and the graph's lines) stand.
            graph = self._graph.loop(ns, known, point_of, None, None, positions)
            neighbours_text = head + self._neighbours_body
        else:
            table, got = as_dicts(neighbours, heard) if small else as_arrays(neighbours, heard)
            graph = self._graph.loop(ns, known, point_of, table, got, positions)
            neighbours_text = neighbours_json(loop, t, table, got)
            self._neighbours_body = neighbours_text[len(head) :]
        channels = [self._ch_states, self._ch_neighbours, self._ch_radio]
        data = [states_json(loop, t, ids, values, point, finite_all, rest), neighbours_text, graph]
        if self._pose_array:
            if self._ch_pose_array < 0:
                self._ch_pose_array = self._channel(TOPIC_POSES, "foxglove.PosesInFrame")
            channels.append(self._ch_pose_array)
            data.append(poses_array_json(ns, values, point, finite_all, heading))
        elif self._uav_poses:
            poses = self._ch_poses
            for uav in ids:
                if uav not in poses:  # registered before the loop's messages: one batch
                    poses[uav] = self._channel(f"/uav/{uav}/pose", "foxglove.PoseInFrame")
            channels += [poses[uav] for uav in ids]
            data += poses_json(ns, values, point, finite_all, heading)
        self._add_many(channels, ns, data, ns, loop)
        self._pending += len(data)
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
        self._add(self._ch_events, ns, event_json(t, kind, uav_id, detail), ns)
        self._pending += 1
        if kind == "radio":
            self._graph.event(detail)

    def record_events(self, events: Sequence[dict[str, Any]]) -> None:
        """Record the entries of a run's event list (``loop_text.event_dict``) not recorded
        yet, and mark each ``recorded``. The list only grows by appending, so only the entries
        since the last call are looked at: a long run costs per event, not per event and loop
        (scanning the whole list every loop was quadratic: 70,000 events in 3 s at 1000 UAVs).
        Events of one time go into the file in one batch (thousands a loop at take-off)."""
        self._check_open()
        new = [e for e in events[self._events_seen :] if not e.get("recorded")]
        self._events_seen = len(events)
        start = 0
        while start < len(new):  # runs of one time (thousands a loop at take-off)
            t = new[start]["t"]
            end = start + 1
            while end < len(new) and new[end]["t"] == t:
                end += 1
            ns = self._epoch_ns + _time_ns(t)
            # Times that round to the same ns go into one batch, as one call per time did.
            while end < len(new) and self._epoch_ns + _time_ns(new[end]["t"]) == ns:
                end += 1
            run = new[start:end]
            self._add_events(ns, events_json(run))
            for e in run:
                if e["kind"] == "radio":
                    self._graph.event(e["detail"])
            start = end
        for e in new:
            e["recorded"] = True

    def _add_events(self, ns: int, batch: list[bytes]) -> None:
        self._add_same(self._ch_events, ns, batch, ns)
        self._pending += len(batch)

    def radio_stats(self, t: float, counters: Mapping[str, int]) -> None:
        """Record the radio's counters (totals since the start) at simulated time ``t``."""
        self._check_open()
        ns = self._epoch_ns + _time_ns(t)
        data = dumps({"t": t, "counters": {k: int(v) for k, v in sorted(counters.items())}})
        self._add(self._ch_radio_stats, ns, data, ns)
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
