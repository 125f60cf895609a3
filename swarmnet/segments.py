"""A run folder's recording in segments: ``run.mcap``, then ``run-1.mcap``, ``run-2.mcap``, ...

A recorder restarted by the supervisor (``swarm run``) must not overwrite what its predecessor
wrote, so it continues into the next free segment of the same folder. ``read_run_folder``
reads every segment and merges them by loop (``swarm plot`` uses it): a loop present in two
segments (the restarted recorder is sent the last seconds again) keeps each UAV's first sample.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from swarmnet.errors import ConfigError
from swarmnet.record import RunData, read_run

FIRST = "run.mcap"
_SEGMENT_RE = re.compile(r"run-(\d+)\.mcap")


def segment_paths(folder: Path) -> list[Path]:
    """The folder's segments in recording order (``run.mcap`` first)."""
    numbered = []
    for p in folder.glob("run-*.mcap"):
        match = _SEGMENT_RE.fullmatch(p.name)
        if match:
            numbered.append((int(match.group(1)), p))
    first = folder / FIRST
    return ([first] if first.is_file() else []) + [p for _, p in sorted(numbered)]


def next_segment(folder: Path) -> Path:
    """Where a (re)started recorder writes: ``run.mcap``, or the next ``run-N.mcap``."""
    existing = segment_paths(folder)
    if not existing:
        return folder / FIRST
    last = _SEGMENT_RE.fullmatch(existing[-1].name)
    n = int(last.group(1)) + 1 if last else 1
    return folder / f"run-{n}.mcap"


def read_run_folder(folder: Path) -> RunData:
    """Every segment of ``folder`` as one ``RunData`` (``ConfigError`` if there is none)."""
    paths = segment_paths(folder)
    if not paths:
        raise ConfigError(f"{folder / FIRST}: no such recording (expected a run.mcap from --out)")
    parts = [read_run(p) for p in paths]
    if len(parts) == 1:
        return parts[0]
    return merge(parts)


def merge(parts: list[RunData]) -> RunData:
    """Segments merged by loop; per (loop, UAV) the first segment's sample wins."""
    uav_ids = tuple(sorted({u for p in parts for u in p.uav_ids}))
    column = {u: i for i, u in enumerate(uav_ids)}
    loops = sorted({int(k) for p in parts for k in p.loops})
    row = {k: i for i, k in enumerate(loops)}
    n, t = len(uav_ids), len(loops)
    positions = np.full((t, n, 3), np.nan)
    velocities = np.full((t, n, 3), np.nan)
    odom = np.full((t, n, 3), np.nan)
    times = np.zeros(t)
    neighbours: list[dict[int, tuple[int, ...]]] = [{} for _ in loops]
    heard: list[dict[int, tuple[int, ...]]] = [{} for _ in loops]
    for part in parts:
        cols = [column[u] for u in part.uav_ids]
        for i, k in enumerate(part.loops):
            r = row[int(k)]
            times[r] = part.t[i]
            for j, c in enumerate(cols):
                if np.isnan(positions[r, c, 0]) and not np.isnan(part.positions[i, j, 0]):
                    positions[r, c] = part.positions[i, j]
                    velocities[r, c] = part.velocities[i, j]
                    odom[r, c] = part.odom_positions[i, j]
            for uid, ids in part.neighbours[i].items():
                neighbours[r].setdefault(uid, ids)
            if part.heard is not None:
                for uid, ids in part.heard[i].items():
                    heard[r].setdefault(uid, ids)
    events = [e for p in parts for e in p.events]
    return RunData(
        meta=parts[0].meta,
        loops=np.array(loops, dtype=np.int64),
        t=times,
        uav_ids=uav_ids,
        positions=positions,
        velocities=velocities,
        odom_positions=odom,
        neighbours=neighbours,
        events=events,
        heard=heard if any(p.heard is not None for p in parts) else None,
        radio_stats=sorted((x for p in parts for x in p.radio_stats), key=lambda x: x[0]),
    )
