"""Algorithm 1 of every UAV of a loop in one compiled call: what ``swarm sim`` runs.

:func:`step_fleet` loops over the UAVs and calls ``swarmnet.core.flock_kernel.swarm_step``
(the twin of ``flocking.swarm_step``, which every UAV process runs) on its rows of the loop's
arrays: the neighbour rows of the tables (grouped by UAV, each UAV's in ascending id), the
obstacle hits of ``batch_obstacle.steering_hits`` (grouped by UAV, nearest first) and the
sides each UAV kept from its previous step (arrays kept between loops). Compiled with the
kernel as one family (``swarmnet.sim.compiled``, no fastmath); also correct, if slow, when
interpreted (the tests run it so too). Without numba, or with ``SWARMNET_JIT=0``,
:func:`kernel` is None and the simulator keeps ``batch_step.swarm_step_batch``; so does a
kinematic run too short to repay loading numba (:func:`worth_compiling`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmnet.core import flock_kernel as fk
from swarmnet.core import neighbour_kernel as nk
from swarmnet.core import obstacle_kernel as ok
from swarmnet.core.batch_obstacle import steering_hits
from swarmnet.core.flock_kernel import OUT_WIDTH, Floats, swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.obstacle_hits import NO_HITS, BatchHits
from swarmnet.core.obstacle_kernel import obstacle_table
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3
from swarmnet.sim import aot, compiled
from swarmnet.sim import hit_kernel as hk

if TYPE_CHECKING:
    from swarmnet.scenario import Scenario


def rows_of(owner: Any, start: int, i: int) -> int:
    """The end of owner ``i``'s rows that begin at ``start`` (``owner`` non-decreasing)."""
    end = start
    while end < len(owner) and owner[end] == i:
        end += 1
    return end


def step_fleet(
    position: Any, velocity: Any, owner: Any, ids: Any, off: Any, vel: Any, stalled: Any,
    hit_owner: Any, hit_index: Any, hit_dist: Any, hit_normal: Any, obs: Any,
    kept_owner: Any, kept_obstacle: Any, kept_side: Any, chosen: Any,
    has_goal: bool, gx: float, gy: float, gz: float, kp: Floats, out: Any,
    new_owner: Any, new_obstacle: Any, new_side: Any,
) -> int:  # fmt: skip
    """``flock_kernel.swarm_step`` of every UAV i: its neighbour rows (those with ``owner``
    i), its hits (``hit_owner`` i) and its kept sides (``kept_owner`` i), each grouped by a
    non-decreasing owner. Row i of ``out`` (N, ``OUT_WIDTH``) gets its result, ``chosen``
    (one per hit) the side chosen (0: none); the sides to keep are written, grouped by UAV,
    into ``new_owner``, ``new_obstacle``, ``new_side`` (room for one per hit); returns how
    many."""
    lo = 0
    h_lo = 0
    s_lo = 0
    kept = 0
    for i in range(position.shape[0]):
        hi = rows_of(owner, lo, i)
        h_hi = rows_of(hit_owner, h_lo, i)
        s_hi = rows_of(kept_owner, s_lo, i)
        r = swarm_step(
            position[i, 0], position[i, 1], position[i, 2],
            velocity[i, 0], velocity[i, 1], velocity[i, 2],
            lo, hi, ids, off, vel, stalled,
            h_lo, h_hi, hit_index, hit_dist, hit_normal, obs,
            s_lo, s_hi, kept_obstacle, kept_side, chosen,
            has_goal, gx, gy, gz, kp,
        )  # fmt: skip
        for c in range(OUT_WIDTH):
            out[i, c] = r[c]
        for m in range(h_lo, h_hi):
            if chosen[m] != 0:
                new_owner[kept] = i
                new_obstacle[kept] = hit_index[m]
                new_side[kept] = chosen[m]
                kept += 1
        lo, h_lo, s_lo = hi, h_hi, s_hi
    return kept


FAMILY = (
    nk.coincident_direction, nk.limit3, nk.separation, nk.slide_within, nk.keep_share,
    nk.keep_clear, ok.ray_blocked, ok.group_of, nk.alignment, nk.cohesion, ok.obstacle,
    fk.swarm_step, rows_of, step_fleet, hk.estimate, hk.select_pairs, hk.rank_hits,
)  # fmt: skip
"""The functions compiled together (``step_fleet`` and everything it calls, and the hits'
selection of ``swarmnet.sim.hit_kernel``)."""

HitKernels = tuple[Callable[..., Any], Callable[..., Any]]
"""``hit_kernel.select_pairs`` and ``rank_hits`` (compiled or not)."""

INTERPRETED_HITS: HitKernels = (hk.select_pairs, hk.rank_hits)


def kernel() -> Callable[..., Any] | None:
    """The compiled ``step_fleet`` (made once per process), or None when compiling is off."""
    twins = compiled.twins_once(FAMILY)
    return None if twins is None else twins["step_fleet"]


def hit_kernels() -> HitKernels | None:
    """The compiled ``select_pairs`` and ``rank_hits``, or None when compiling is off."""
    twins = compiled.twins_once(FAMILY)
    return None if twins is None else (twins["select_pairs"], twins["rank_hits"])


COMPILED_FROM_UAV_LOOPS = 10_000
"""UAVs x loops from which a kinematic run is compiled. Measured (CPU s, ``swarm sim WORLD
--out``, cache warm, 3 runs each, load 37-75 on the shared 2 cores): loading numba and the
run's kernels costs 0.26-0.30 s (``compiled.numba_ready`` 0.27, the kernels 0.02); the
compiled loop saves 30-51 us per UAV-loop (boids_3d_4 30, split_merge 31, forest9_3d 36,
nav_3d_5 39, cylinder_3d_5 44, wall_planar_6 51), so it repays the loading from 5,900-9,200
UAV-loops. From 10,000 (above every break-even measured) a run saves at least what it loads;
below, interpreted, a run is never slower for numba being installed."""


def worth_compiling(scenario: Scenario) -> bool:
    """Whether the batch engine runs ``scenario`` compiled: compiling on, and
    ``SWARMNET_JIT=1``, or multirotor (its flight kernel loads numba anyway, and saves
    milliseconds a UAV-loop), or the kernel built ahead of time (``swarmnet.sim.aot``), or
    at least :data:`COMPILED_FROM_UAV_LOOPS` UAV-loops."""
    if not compiled.enabled():
        return False
    if compiled.forced() or scenario.fidelity == "multirotor" or aot.available(FAMILY):
        return True  # built ahead of time: no numba to load, every run gains
    return len(scenario.uav_ids) * scenario.loops >= COMPILED_FROM_UAV_LOOPS


def compile_pending(scenario: Scenario | None = None) -> bool:
    """Whether making the kernel (for ``scenario``, if given: only if it is
    :func:`worth_compiling`) will compile it (seconds) rather than load it."""
    return (
        (scenario is None or worth_compiling(scenario))
        and compiled.enabled()
        and not compiled.made(FAMILY)
        and not compiled.is_cached(FAMILY, "step_fleet")
    )


def make(
    n: int,
    field: ObstacleField | None,
    goal: Vec3 | None,
    altitude_limits: tuple[float, float],
    params: SwarmParams,
) -> CompiledFlock | None:
    """A ``CompiledFlock`` of ``n`` UAVs with the compiled kernel, warmed (compiled or
    loaded), or None when compiling is off."""
    step, hits = kernel(), hit_kernels()
    if step is None or hits is None:
        return None
    flock = CompiledFlock(n, field, goal, altitude_limits, params, step, hits)
    flock.warm()
    return flock


_NO_INTS = np.zeros(0, np.int64)


class CompiledFlock:
    """Algorithm 1 of a swarm loop after loop with ``step`` (``step_fleet``, compiled or
    not); keeps each UAV's steer-around sides between loops as arrays. The obstacle hits of
    an FCL field come from ``hits`` (``hit_kernel``'s, compiled or not) if given, else (and
    on a closed-form field) from ``steering_hits``."""

    def __init__(
        self,
        n: int,
        field: ObstacleField | None,
        goal: Vec3 | None,
        altitude_limits: tuple[float, float],
        params: SwarmParams,
        step: Callable[..., Any],
        hits: HitKernels | None = None,
    ) -> None:
        self._n = n
        self._field = field if field is not None and len(field) else None
        self._obs = np.zeros(0) if self._field is None else obstacle_table(self._field.arrays)
        self._goal = goal
        self._params = params
        self._kp = fk.constants(params, altitude_limits)
        self._step = step
        self._hit_kernels = (
            hits if self._field is not None and not self._field.closed_form else None
        )
        self.kept_owner = _NO_INTS
        """The kept sides: UAV (non-decreasing), obstacle, side (+1 / -1)."""
        self.kept_obstacle = _NO_INTS
        self.kept_side = _NO_INTS
        self._table: tuple[float, np.ndarray, tuple[int, int, int, int, float]] | None = None
        self.last: np.ndarray = np.zeros((n, OUT_WIDTH))
        """The last loop's results (N, ``OUT_WIDTH``)."""

    def warm(self) -> float:
        """Call the kernels once on no UAVs (compiles or loads them); their wall seconds."""
        empty = np.zeros((0, 3))

        def call() -> None:
            saved = self._n
            self._n = 0
            try:
                self.step(empty, empty, _NO_INTS, _NO_INTS, empty, empty, np.zeros(0, bool))
            finally:
                self._n = saved
            if self._hit_kernels is not None and self._field is not None:
                select, rank = self._hit_kernels
                max_range, rows, grid = self._grid(self._field)
                arrays = self._field.arrays
                select(
                    empty, empty, rows, *grid, arrays.lo, arrays.hi, self._obs, False,
                    0.0, 0.0, 0.0, self._kp, _NO_INTS, _NO_INTS,
                )  # fmt: skip
                rank(_NO_INTS, _NO_INTS, np.zeros(0), empty, max_range, _NO_INTS, _NO_INTS,
                     np.zeros(0), np.zeros((0, 3)))  # fmt: skip

        return compiled.warm("flocking", call)

    def step(
        self,
        position: np.ndarray,
        velocity: np.ndarray,
        owner: np.ndarray,
        ids: np.ndarray,
        offset: np.ndarray,
        nb_velocity: np.ndarray,
        stalled: np.ndarray,
        hits: BatchHits | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) targets and new velocities (m/loop): ``swarm_step_batch``'s, bit for bit.

        The neighbours as ``NeighbourRows``'s fields (``owner`` non-decreasing, each UAV's
        rows in ascending ``ids``); ``hits`` as ``steering_hits`` gives them (computed here
        when not passed)."""
        n = self._n
        position = np.ascontiguousarray(position, dtype=np.float64)
        velocity = np.ascontiguousarray(velocity, dtype=np.float64)
        goal = self._goal
        if hits is None:
            hits = self._hits(position, velocity)
        p = len(hits.index)
        chosen = np.zeros(p, np.int64)
        new_owner, new_obstacle, new_side = (np.empty(p, np.int64) for _ in range(3))
        out = np.empty((n, OUT_WIDTH))
        gx, gy, gz = (0.0, 0.0, 0.0) if goal is None else (goal[0], goal[1], goal[2])
        kept = self._step(
            position, velocity, np.ascontiguousarray(owner, np.int64),
            np.ascontiguousarray(ids, np.int64),
            np.ascontiguousarray(offset, np.float64).reshape(-1),
            np.ascontiguousarray(nb_velocity, np.float64).reshape(-1),
            np.ascontiguousarray(stalled, np.bool_),
            np.ascontiguousarray(hits.uav, np.int64), np.ascontiguousarray(hits.index, np.int64),
            np.ascontiguousarray(hits.distance, np.float64),
            np.ascontiguousarray(hits.normal, np.float64).reshape(-1), self._obs,
            self.kept_owner, self.kept_obstacle, self.kept_side, chosen,
            goal is not None, float(gx), float(gy), float(gz), self._kp, out,
            new_owner, new_obstacle, new_side,
        )  # fmt: skip
        self.kept_owner = new_owner[:kept]
        self.kept_obstacle = new_obstacle[:kept]
        self.kept_side = new_side[:kept]
        self.last = out
        return out[:, 0:3], out[:, 3:6]

    def _hits(self, position: np.ndarray, velocity: np.ndarray) -> BatchHits:
        """The hits ``steering_hits`` gives ``swarm_step_batch`` (ranks left at 0: the step
        needs only their order), or only those of them that add a term (``hit_kernel``)."""
        field = self._field
        if field is None or not len(position):
            return NO_HITS
        if self._hit_kernels is not None:
            return self._fcl_hits(field, position, velocity, *self._hit_kernels)
        if self._goal is not None:
            to_goal = np.asarray(self._goal, dtype=float) - position
            sq = to_goal * to_goal
            reach = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
        else:
            to_goal, reach = velocity, np.full(len(position), np.inf)
        return steering_hits(field, position, to_goal, reach, self._params.obstacle)

    def _grid(
        self, field: ObstacleField
    ) -> tuple[float, np.ndarray, tuple[int, int, int, int, float]]:
        """The look-ahead range, ``ObstacleArrays.table``'s candidates per cell for it and
        its grid (origin x, y, shape x, y, cell), found once."""
        if self._table is None:
            o = self._params.obstacle
            max_range = max(o.range_m, o.lookahead_m)
            rows, origin, shape = field.arrays.table(max_range)
            grid = (int(origin[0]), int(origin[1]), int(shape[0]), int(shape[1]))
            self._table = (max_range, rows, (*grid, float(field.arrays.cell)))
        return self._table

    def _fcl_hits(
        self,
        field: ObstacleField,
        position: np.ndarray,
        velocity: np.ndarray,
        select: Callable[..., Any],
        rank: Callable[..., Any],
    ) -> BatchHits:
        """``hit_kernel``'s pairs, FCL's distances and normals for them, nearest first."""
        max_range, rows, grid = self._grid(field)
        cap = len(position) * rows.shape[1]
        uav, index = np.empty(cap, np.int64), np.empty(cap, np.int64)
        g = self._goal if self._goal is not None else (0.0, 0.0, 0.0)
        arrays = field.arrays
        count = select(
            position, velocity, rows, *grid, arrays.lo, arrays.hi, self._obs,
            self._goal is not None, float(g[0]), float(g[1]), float(g[2]), self._kp, uav, index,
        )  # fmt: skip
        if count == 0:
            return NO_HITS
        uav, index = uav[:count], index[:count]
        points = position.tolist()
        found = [
            field.query(j, points[i]) for i, j in zip(uav.tolist(), index.tolist(), strict=True)
        ]
        dist = np.array([h.distance for h in found])
        normal = np.array([h.normal for h in found], np.float64).reshape(-1, 3)
        out = (np.empty(count, np.int64), np.empty(count, np.int64), np.empty(count),
               np.empty((count, 3)))  # fmt: skip
        kept = rank(uav, index, dist, normal, max_range, *out)
        hit_uav, hit_index, hit_dist, hit_normal = (a[:kept] for a in out)
        return BatchHits(hit_uav, np.zeros(kept, np.int64), hit_index, hit_dist, hit_normal, 0)

    def sides(self, i: int) -> dict[int, int]:
        """UAV ``i``'s kept sides as ``StepResult.sides``."""
        mine = self.kept_owner == i
        return dict(
            zip(self.kept_obstacle[mine].tolist(), self.kept_side[mine].tolist(), strict=True)
        )
