"""The truncation-tolerant reader of a run's MCAP file (``read_run`` -> ``RunData``)."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Channel, Chunk, McapRecord, Message, Metadata
from mcap.stream_reader import StreamReader, breakup_chunk

from swarmnet.errors import CodecError, ConfigError
from swarmnet.record.schema import (
    TOPIC_EVENTS,
    TOPIC_NEIGHBOURS,
    TOPIC_RADIO_STATS,
    TOPIC_SCENARIO,
    TOPIC_STATES,
)

_MAGIC = b"\x89MCAP0\r\n"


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
    heard: list[dict[int, tuple[int, ...]]] | None = None
    """Per loop, whom each UAV heard that loop; None for a recording without it."""
    radio_stats: list[tuple[float, dict[str, int]]] = field(default_factory=list)
    """(simulated time, the radio's counters so far), in time order; ~1 per second."""


_READ = (TOPIC_STATES, TOPIC_NEIGHBOURS, TOPIC_EVENTS, TOPIC_SCENARIO, TOPIC_RADIO_STATS)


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
    heard_msgs: dict[int, dict[int, tuple[int, ...]]] = {}
    radio_stats: list[tuple[float, dict[str, int]]] = []
    events: list[dict[str, Any]] = []
    for record in _good_records(path):
        if isinstance(record, Channel):
            topics[record.id] = record.topic
        elif isinstance(record, Metadata) and record.name == "scenario":
            if "json" in record.metadata:
                meta_from_metadata = json.loads(record.metadata["json"])
        elif isinstance(record, Message):
            topic = topics.get(record.channel_id)
            if topic not in _READ:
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
                heard_msgs[int(msg["loop"])] = {
                    int(n["id"]): tuple(int(i) for i in n["heard"])
                    for n in msg["neighbours"]
                    if "heard" in n
                }
            elif topic == TOPIC_EVENTS:
                events.append(msg)
            elif topic == TOPIC_RADIO_STATS:
                radio_stats.append(
                    (float(msg["t"]), {str(k): int(v) for k, v in msg["counters"].items()})
                )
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
        heard=[heard_msgs.get(int(loop), {}) for loop in loops]
        if any(heard_msgs.values())
        else None,
        radio_stats=sorted(radio_stats, key=lambda item: item[0]),
    )
