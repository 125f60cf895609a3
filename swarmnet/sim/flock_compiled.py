"""Algorithm 1 of every UAV of a loop in one compiled call: what ``swarm sim`` runs.

:func:`step_fleet` loops over the UAVs and calls ``swarmnet.core.flock_kernel.swarm_step``
(the twin of ``flocking.swarm_step``, which every UAV process runs) on its rows of the loop's
arrays: the neighbour rows of the tables (grouped by UAV, each UAV's in ascending id), the
obstacle hits of ``batch_obstacle.steering_hits`` (grouped by UAV, nearest first) and the
sides each UAV kept from its previous step. Compiled with the kernel as one family
(``swarmnet.sim.compiled``, no fastmath); also correct, if slow, when interpreted (the tests
run it so too). Without numba, or with ``SWARMNET_JIT=0``, :func:`kernel` is None and the
simulator keeps ``batch_step.swarm_step_batch``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from swarmnet.core import flock_kernel as fk
from swarmnet.core.batch_obstacle import steering_hits
from swarmnet.core.flock_kernel import Floats, swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.obstacle_arrays import NO_HITS, BatchHits, ObstacleArrays
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3
from swarmnet.sim import compiled

OUT_WIDTH = 21
"""Floats per UAV that :func:`step_fleet` writes (``flock_kernel.swarm_step``'s result)."""


def step_fleet(
    position: Any, velocity: Any, row_start: Any, ids: Any, off: Any, vel: Any, stalled: Any,
    hit_start: Any, hit_index: Any, hit_dist: Any, hit_normal: Any, obs: Any,
    kept_start: Any, kept_obstacle: Any, kept_side: Any, chosen: Any,
    has_goal: bool, gx: float, gy: float, gz: float, kp: Floats, out: Any,
) -> None:  # fmt: skip
    """``flock_kernel.swarm_step`` of every UAV i (rows ``row_start[i]:row_start[i + 1]``
    of the neighbour arrays, ``hit_start[i]:...`` of the hits, ``kept_start[i]:...`` of the
    kept sides); row i of ``out`` (N, ``OUT_WIDTH``) gets its result, ``chosen`` (one per
    hit) the sides chosen."""
    for i in range(position.shape[0]):
        r = swarm_step(
            position[i, 0], position[i, 1], position[i, 2],
            velocity[i, 0], velocity[i, 1], velocity[i, 2],
            row_start[i], row_start[i + 1], ids, off, vel, stalled,
            hit_start[i], hit_start[i + 1], hit_index, hit_dist, hit_normal, obs,
            kept_start[i], kept_start[i + 1], kept_obstacle, kept_side, chosen,
            has_goal, gx, gy, gz, kp,
        )  # fmt: skip
        for c in range(OUT_WIDTH):
            out[i, c] = r[c]


FAMILY = (
    fk.coincident_direction, fk.limit3, fk.separation, fk.keep_clear, fk.ray_blocked,
    fk.group_of, fk.alignment, fk.cohesion, fk.obstacle, fk.swarm_step, step_fleet,
)  # fmt: skip
"""The functions compiled together (``step_fleet`` and everything it calls)."""


def kernel() -> Callable[..., Any] | None:
    """The compiled ``step_fleet`` (made once per process), or None when compiling is off."""
    twins = compiled.twins_once(FAMILY)
    return None if twins is None else twins["step_fleet"]


def compile_pending() -> bool:
    """Whether making the kernel will compile it (seconds) rather than load it."""
    return (
        compiled.enabled()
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
    step = kernel()
    if step is None:
        return None
    flock = CompiledFlock(n, field, goal, altitude_limits, params, step)
    flock.warm()
    return flock


def obstacle_table(arrays: ObstacleArrays) -> np.ndarray:
    """The obstacles as ``flock_kernel``'s flat table (``OBSTACLE_WIDTH`` floats each): the
    very numbers ``geometry`` takes from the obstacles (``half`` is ``size / 2``)."""
    table = np.zeros((arrays.size, fk.OBSTACLE_WIDTH))
    table[:, 0] = arrays.cylinder
    table[:, 1:3] = arrays.centre
    table[:, 3] = arrays.radius
    table[:, 4:6] = arrays.half[:, :2]
    table[:, 6] = arrays.z_lo
    table[:, 7] = arrays.z_hi
    table[:, 8:10] = arrays.box_size[:, :2]
    return table.reshape(-1)


def starts(owner: np.ndarray, n: int) -> np.ndarray:
    """(N + 1,) CSR bounds of rows grouped by a non-decreasing ``owner``."""
    bounds = np.zeros(n + 1, np.int64)
    if len(owner):
        np.cumsum(np.bincount(owner, minlength=n), out=bounds[1:])
    return bounds


_NO_INTS = np.zeros(0, np.int64)


class CompiledFlock:
    """Algorithm 1 of a swarm loop after loop with ``step`` (``step_fleet``, compiled or
    not); keeps each UAV's steer-around sides between loops as arrays."""

    def __init__(
        self,
        n: int,
        field: ObstacleField | None,
        goal: Vec3 | None,
        altitude_limits: tuple[float, float],
        params: SwarmParams,
        step: Callable[..., Any],
    ) -> None:
        self._n = n
        self._field = field if field is not None and len(field) else None
        self._obs = np.zeros(0) if self._field is None else obstacle_table(self._field.arrays)
        self._goal = goal
        self._params = params
        self._kp = fk.constants(params, altitude_limits)
        self._step = step
        self.kept_start = np.zeros(n + 1, np.int64)
        self.kept_obstacle = _NO_INTS
        self.kept_side = _NO_INTS
        self.last: np.ndarray = np.zeros((n, OUT_WIDTH))
        """The last loop's results (N, ``OUT_WIDTH``)."""

    def warm(self) -> float:
        """Call the kernel once on no UAVs (compiles or loads it); its wall seconds."""
        empty = np.zeros((0, 3))
        saved = self._n, self.kept_start
        self._n, self.kept_start = 0, np.zeros(1, np.int64)
        try:
            return compiled.warm(
                "flocking",
                lambda: self.step(
                    empty, empty, _NO_INTS, _NO_INTS, empty, empty, np.zeros(0, bool)
                ),
            )
        finally:
            self._n, self.kept_start = saved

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
        chosen = np.zeros(len(hits.index), np.int64)
        out = np.empty((n, OUT_WIDTH))
        gx, gy, gz = (0.0, 0.0, 0.0) if goal is None else (goal[0], goal[1], goal[2])
        self._step(
            position, velocity, starts(owner, n), np.ascontiguousarray(ids, np.int64),
            np.ascontiguousarray(offset, np.float64).reshape(-1),
            np.ascontiguousarray(nb_velocity, np.float64).reshape(-1),
            np.ascontiguousarray(stalled, np.bool_),
            starts(hits.uav, n), np.ascontiguousarray(hits.index, np.int64),
            np.ascontiguousarray(hits.distance, np.float64),
            np.ascontiguousarray(hits.normal, np.float64).reshape(-1), self._obs,
            self.kept_start, self.kept_obstacle, self.kept_side, chosen,
            goal is not None, float(gx), float(gy), float(gz), self._kp, out,
        )  # fmt: skip
        kept = np.flatnonzero(chosen)
        self.kept_start = starts(hits.uav[kept], n)
        self.kept_obstacle = hits.index[kept].astype(np.int64)
        self.kept_side = chosen[kept]
        self.last = out
        return out[:, 0:3], out[:, 3:6]

    def _hits(self, position: np.ndarray, velocity: np.ndarray) -> BatchHits:
        """``steering_hits`` with the heading and reach ``swarm_step_batch`` gives it."""
        if self._field is None or not len(position):
            return NO_HITS
        if self._goal is not None:
            to_goal = np.asarray(self._goal, dtype=float) - position
            sq = to_goal * to_goal
            reach = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
        else:
            to_goal, reach = velocity, np.full(len(position), np.inf)
        return steering_hits(self._field, position, to_goal, reach, self._params.obstacle)

    def sides(self, i: int) -> dict[int, int]:
        """UAV ``i``'s kept sides as ``StepResult.sides``."""
        lo, hi = int(self.kept_start[i]), int(self.kept_start[i + 1])
        return dict(
            zip(self.kept_obstacle[lo:hi].tolist(), self.kept_side[lo:hi].tolist(), strict=True)
        )
