"""A recorded run, watched again: recording -> dashboard ``Snapshot``s, and the player's state.

``swarm replay DIR`` (``cli.replay_cmd``) draws the live dashboard's ``render`` from a
recording instead of a running swarm. This module holds the parts without a terminal:

- ``Recording.load(DIR)`` reads the run through ``swarmnet.segments.read_run_folder`` (the
  project's reader: every segment of the folder, torn files up to the last good chunk) and
  precomputes what the dashboard shows per UAV and loop (speed, neighbour count, nearest
  neighbour, nearest obstacle);
- ``Recording.snapshot(index)`` is the ``Snapshot`` of one recorded loop. What a recording
  does not hold is shown as not known (message age, neighbour age, the UAV's own status); the
  radio panel shows the radio's counters as last recorded (``/swarm/radio_stats``, about once
  a second) and the radio graph of the loop: links heard both ways, one way, held from an
  earlier loop but not heard in this one, lost since the loop before;
- ``Player`` is the playback position: replay time advancing at ``speed`` times the wall
  clock, pause, seek by seconds or loops, faster/slower. Pure: the caller hands it the wall
  seconds that passed (``advance``) and the keys pressed (``press``).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Final

import numpy as np

from swarmnet.core.geometry import ObstacleField
from swarmnet.core.types import Vec3
from swarmnet.dashboard.snapshot import ALIVE, LOST, WAITING, Event, Snapshot, UavRow
from swarmnet.errors import ConfigError
from swarmnet.evaluation import OBSTACLE_RANGE_M
from swarmnet.radio_graph import classify, links
from swarmnet.scenario import obstacles_from_meta

if TYPE_CHECKING:  # the reader needs mcap: loaded only when a recording is
    from swarmnet.record import RunData

SPEEDS: Final = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
"""The speeds ``+`` and ``-`` step through."""
SEEK_S: Final = 5.0


@dataclass(frozen=True)
class Recording:
    """A run as the dashboard draws it, loop by loop."""

    name: str
    run: RunData
    speed: np.ndarray  # (T, N) m/s, NaN where no sample
    nearest_uav: np.ndarray  # (T, N) m, NaN where not known
    nearest_obstacle: np.ndarray  # (T, N) m, NaN where farther than OBSTACLE_RANGE_M

    @classmethod
    def load(cls, where: Path) -> Recording:
        """Read ``where`` (a run folder or its ``run.mcap``); ``ConfigError`` if unreadable."""
        from swarmnet.record import read_run
        from swarmnet.segments import read_run_folder

        # A run folder may hold several segments (a restarted recorder): read as one.
        run = read_run_folder(where) if where.is_dir() else read_run(where)
        if not len(run.t):
            raise ConfigError(f"{where}: the recording holds no loop")
        return cls.from_run(run, name=where.name)

    @classmethod
    def from_run(cls, run: RunData, *, name: str = "replay") -> Recording:
        """The dashboard's view of ``run``: speeds (m/s), nearest UAV and nearest obstacle (m) of
        every UAV at every loop."""
        pos = run.positions
        speed = np.linalg.norm(run.velocities, axis=2)
        n = pos.shape[1]
        nearest = np.full(pos.shape[:2], np.nan)
        for k in range(pos.shape[0]):  # one loop at a time: (N, N) distances, not (T, N, N)
            dist = np.linalg.norm(pos[k, :, None, :] - pos[k, None, :, :], axis=2)
            dist[np.isnan(dist)] = np.inf
            dist[np.arange(n), np.arange(n)] = np.inf
            row = dist.min(axis=1) if n > 1 else np.full(n, np.inf)
            nearest[k] = np.where(np.isfinite(row), row, np.nan)
        obstacles = np.full(pos.shape[:2], np.nan)
        field = ObstacleField(tuple(obstacles_from_meta(run.meta)))
        if len(field):
            for k in range(pos.shape[0]):
                for i in range(n):
                    p = pos[k, i]
                    if np.all(np.isfinite(p)):
                        d = field.nearest_distance((p[0], p[1], p[2]), OBSTACLE_RANGE_M)
                        obstacles[k, i] = d if math.isfinite(d) else np.nan
        return cls(name, run, speed, nearest, obstacles)

    @property
    def loops(self) -> int:
        """How many loops the run recorded."""
        return len(self.run.t)

    @property
    def start_s(self) -> float:
        """Time of the first recorded loop (s, the recording's clock)."""
        return float(self.run.t[0])

    @property
    def end_s(self) -> float:
        """Time of the last recorded loop (s, the recording's clock)."""
        return float(self.run.t[-1])

    def index_at(self, t: float) -> int:
        """The newest recorded loop at replay time ``t`` (the first loop before it starts)."""
        return max(0, bisect.bisect_right(self.run.t.tolist(), t + 1e-9) - 1)

    def snapshot(self, index: int) -> Snapshot:
        """The dashboard ``Snapshot`` of recorded loop ``index``."""
        run, meta = self.run, self.run.meta
        t = float(run.t[index])
        rows = []
        for col, uid in enumerate(run.uav_ids):
            p = run.positions[index, col]
            if not np.all(np.isfinite(p)):
                seen = bool(np.any(np.isfinite(run.positions[: index + 1, col, 0])))
                rows.append(UavRow(uid, LOST if seen else WAITING))
                continue
            heard = run.neighbours[index].get(uid)
            rows.append(
                UavRow(
                    uid,
                    ALIVE,
                    position=(float(p[0]), float(p[1]), float(p[2])),
                    speed_mps=_known(self.speed[index, col]),
                    neighbours=None if heard is None else len(heard),
                    nearest_neighbour_m=_known(self.nearest_uav[index, col]),
                    nearest_obstacle_m=_known(self.nearest_obstacle[index, col]),
                    stamp=t,
                )
            )
        goal = meta.get("goal")
        goal_vec: Vec3 | None = None
        if isinstance(goal, list) and len(goal) >= 2:
            goal_vec = (float(goal[0]), float(goal[1]), float(goal[2]) if len(goal) > 2 else 0.0)
        events = tuple(
            Event(float(e["t"]), str(e["kind"]), e.get("uav_id"), str(e.get("detail", "")))
            for e in run.events
            if float(e["t"]) <= t + 1e-9
        )
        return Snapshot(
            run=self.name,
            elapsed_s=t,
            uavs=tuple(rows),
            scenario=meta.get("name"),
            mode=meta.get("mode"),
            sim_time_s=t,
            obstacles=tuple(obstacles_from_meta(meta)),
            goal=goal_vec,
            goal_tolerance_m=_float_or_none(meta.get("goal_tolerance")),
            uav_radius_m=_float_or_none(meta.get("uav_radius")),
            radio=self.radio_counters(t) + self.radio_graph(index),
            radio_age_s=self.radio_age(t),
            events=events,
        )

    def _stats_at(self, t: float) -> tuple[float, dict[str, int]] | None:
        stats = self.run.radio_stats
        i = bisect.bisect_right([s[0] for s in stats], t + 1e-9) - 1
        return stats[i] if i >= 0 else None

    def radio_counters(self, t: float) -> tuple[tuple[str, float], ...]:
        """The radio's counters as last recorded at or before ``t`` (none before the first)."""
        found = self._stats_at(t)
        return () if found is None else tuple(found[1].items())

    def radio_age(self, t: float) -> float | None:
        """Seconds since the radio's counters were last recorded at ``t``; None before."""
        found = self._stats_at(t)
        return None if found is None else t - found[0]

    def radio_graph(self, index: int) -> tuple[tuple[str, float], ...]:
        """The loop's radio graph as counts: links heard both ways, heard one way, held from
        an earlier loop but not heard in this one, and lost since the loop before."""
        run = self.run
        pos = self._positions(index)
        heard = None if run.heard is None else run.heard[index]
        mutual, one_way, held = classify(run.neighbours[index], heard, pos)
        lost = 0
        if index > 0:
            before = self._positions(index - 1)
            then = set().union(*links(run.neighbours[index - 1], before))
            now = set().union(*links(run.neighbours[index], pos))
            lost = len({p for p in then - now if p[0] in pos and p[1] in pos})
        return (("heard", len(mutual)), ("1-way", len(one_way)), ("held", len(held)),
                ("lost", lost))  # fmt: skip

    def _positions(self, index: int) -> dict[int, Vec3]:
        out: dict[int, Vec3] = {}
        for col, uid in enumerate(self.run.uav_ids):
            p = self.run.positions[index, col]
            if np.all(np.isfinite(p)):
                out[uid] = (float(p[0]), float(p[1]), float(p[2]))
        return out


def _known(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _float_or_none(value: object) -> float | None:
    return float(value) if isinstance(value, int | float) else None


@dataclass(frozen=True)
class Player:
    """Where the replay is: ``t`` (recording seconds), ``speed`` (x real time), ``paused``."""

    start_s: float
    end_s: float
    dt_s: float
    """Loop period: what one step (``,`` / ``.``) moves."""
    t: float
    speed: float = 1.0
    paused: bool = False

    @classmethod
    def of(cls, recording: Recording, speed: float = 1.0) -> Player:
        """A player at the start of ``recording``, one step a loop period, at ``speed`` times real
        time (``ConfigError`` unless > 0)."""
        if not speed > 0:
            raise ConfigError(f"--speed: must be > 0, got {speed}")
        t = recording.run.t
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.1
        return cls(recording.start_s, recording.end_s, dt, recording.start_s, speed)

    @property
    def at_end(self) -> bool:
        """True once ``t`` has reached the last recorded loop."""
        return self.t >= self.end_s - 1e-9

    def advance(self, wall_s: float) -> Player:
        """``wall_s`` seconds of the wall clock later."""
        if self.paused or wall_s <= 0:
            return self
        return self._at(self.t + wall_s * self.speed)

    def _at(self, t: float) -> Player:
        return replace(self, t=min(self.end_s, max(self.start_s, t)))

    def press(self, key: str) -> Player | None:
        """The player after ``key`` (see ``KEYS``); None means quit."""
        if key in ("q", "Q", "\x1b", "\x03"):
            return None
        if key == " ":
            return replace(self, paused=not self.paused)
        if key in ("right", "l"):
            return self._at(self.t + SEEK_S)
        if key in ("left", "h"):
            return self._at(self.t - SEEK_S)
        if key == ".":
            return replace(self._at(self.t + self.dt_s), paused=True)
        if key == ",":
            return replace(self._at(self.t - self.dt_s), paused=True)
        if key in ("+", "="):
            return replace(self, speed=_step_speed(self.speed, +1))
        if key in ("-", "_"):
            return replace(self, speed=_step_speed(self.speed, -1))
        if key in ("home", "0"):
            return self._at(self.start_s)
        if key in ("end",):
            return self._at(self.end_s)
        return self

    def status(self) -> str:
        """One line: state, speed, position, and the keys."""
        state = "paused" if self.paused else ("end" if self.at_end else "playing")
        return (
            f"replay {state} · {self.speed:g}x · t {self.t:.1f} / {self.end_s:.1f} s · "
            f"space pause · ←/→ {SEEK_S:g} s · ,/. loop · +/- speed · q quit"
        )


KEYS: Final = {
    "space": "pause / resume",
    "→ / l, ← / h": f"seek {SEEK_S:g} s forward / back",
    ". / ,": "one loop forward / back (pauses)",
    "+ / -": "faster / slower (" + ", ".join(f"{s:g}" for s in SPEEDS) + "x)",
    "0 / Home, End": "start, end",
    "q / Esc / Ctrl-C": "quit",
}


def _step_speed(speed: float, direction: int) -> float:
    if direction > 0:
        return next((s for s in SPEEDS if s > speed * (1 + 1e-9)), SPEEDS[-1])
    return next((s for s in reversed(SPEEDS) if s < speed * (1 - 1e-9)), SPEEDS[0])
