"""Algorithm 1 of one UAV through the simulator's compiled kernel, at N = 1 (issue 13).

A UAV process stepped with ``flocking.swarm_step``, plain Python: at 64 UAVs about 100 of
its ~180 µs step phase hot, and 3-4x that in a real run, where 64 interpreters take turns on
2 cores and every bytecode and object more is working set. ``swarm sim`` runs the same step
compiled: ``flock_kernel.swarm_step``, ``flocking.swarm_step``'s twin bit for bit
(``tests/property/test_flock_kernel.py``), for every UAV of a loop through
``swarmnet.sim.flock_compiled.step_fleet``, which ``swarmnet.sim.aot`` builds ahead of time
into an extension module that loads with numpy only (no numba). :class:`KernelStep` calls
that entry point for one UAV: its neighbour rows as arrays (straight from a column table,
``swarmnet.core.column_agent``, or from a ``Neighbour`` list), its obstacle hits as
``flocking.swarm_step`` finds them (``ObstacleField.within``, nearest first) and the sides it
kept, and returns the ``StepResult`` ``flocking.swarm_step`` would, the same bits
(``tests/property/test_kernel_step.py``).

The kernel comes in as a callable (the runtime loads it: ``swarmnet.runtime.uav_kernel``), so
this module stays pure. It is called without the type guard of ``swarmnet.sim.aot``: every
array is made here with the exact dtype, shape and order ``aot.FAMILIES`` declares for
``step_fleet`` (a pycc module checks only item sizes); the tests run it on the built module.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from swarmnet.core.flock_kernel import OUT_WIDTH, constants
from swarmnet.core.flocking import Forces, StepResult
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.obstacle_kernel import obstacle_table
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Vec3

_INTS = np.zeros(0, np.int64)
_FLOATS = np.zeros(0)


class KernelStep:
    """``flocking.swarm_step`` of one UAV (its field, goal and altitude limits fixed) through
    ``step_fleet`` (compiled, or interpreted in the tests)."""

    def __init__(
        self,
        kernel: Callable[..., Any],
        field: ObstacleField | None,
        goal: Vec3 | None,
        altitude_limits: tuple[float, float],
    ) -> None:
        self._kernel = kernel
        self._field = field if field is not None and len(field) else None
        self._obs = _FLOATS if self._field is None else obstacle_table(self._field.arrays)
        self._has_goal = goal is not None
        g = goal if goal is not None else (0.0, 0.0, 0.0)
        self._goal = (float(g[0]), float(g[1]), float(g[2]))
        self._limits = altitude_limits
        self._params: SwarmParams | None = None
        self._kp: tuple[float, ...] = ()
        self._owner = _INTS
        """Zeros: every row is UAV 0's (sliced to the rows of a call)."""
        self._position = np.zeros((1, 3))
        self._velocity = np.zeros((1, 3))
        self._out = np.zeros((1, OUT_WIDTH))

    def _constants(self, params: SwarmParams) -> tuple[float, ...]:
        """``flock_kernel.constants`` of ``params`` (found again only for other params: an
        adapted step's, ``swarmnet.core.staleness``)."""
        if params is not self._params:
            self._kp = constants(params, self._limits)
            self._params = params
        return self._kp

    def _zeros(self, n: int) -> np.ndarray:
        if len(self._owner) < n:
            self._owner = np.zeros(max(n, 2 * len(self._owner), 64), np.int64)
        return self._owner[:n]

    def step(
        self,
        position: Vec3,
        velocity: Vec3,
        ids: np.ndarray,
        offsets: np.ndarray,
        velocities: np.ndarray,
        stalled: np.ndarray,
        params: SwarmParams,
        sides: Mapping[int, int],
    ) -> StepResult:
        """``flocking.swarm_step(position, velocity, neighbours, field, goal, limits, params,
        sides)`` for the neighbours given as rows in ascending id: ``ids`` (M,) int64,
        ``offsets`` and ``velocities`` (M, 3) float64 C-ordered (m, m/loop), ``stalled`` (M,)
        bool."""
        kp = self._constants(params)
        m = len(ids)
        hit_index, hit_dist, hit_normal = _INTS, _FLOATS, _FLOATS
        h = 0
        if self._field is not None:
            o = params.obstacle
            hits = self._field.within(position, max(o.range_m, o.lookahead_m))
            h = len(hits)
            if h:
                hit_index = np.array([x.index for x in hits], np.int64)
                hit_dist = np.array([x.distance for x in hits], np.float64)
                hit_normal = np.array([x.normal for x in hits], np.float64).reshape(-1)
        if sides:
            kept_obstacle = np.array(list(sides), np.int64)
            kept_side = np.array(list(sides.values()), np.int64)
        else:
            kept_obstacle = kept_side = _INTS
        chosen = np.zeros(h, np.int64) if h else _INTS
        new_owner, new_obstacle, new_side = (
            (np.empty(h, np.int64) for _ in range(3)) if h else (_INTS, _INTS, _INTS)
        )
        pos, vel, out = self._position, self._velocity, self._out
        pos[0] = position
        vel[0] = velocity
        gx, gy, gz = self._goal
        kept = self._kernel(
            pos, vel, self._zeros(m), ids, offsets.reshape(-1), velocities.reshape(-1), stalled,
            self._zeros(h), hit_index, hit_dist, hit_normal, self._obs,
            self._zeros(len(kept_obstacle)), kept_obstacle, kept_side, chosen,
            self._has_goal, gx, gy, gz, kp, out,
            new_owner, new_obstacle, new_side,
        )  # fmt: skip
        r = out[0].tolist()
        chose = (
            dict(zip(new_obstacle[:kept].tolist(), new_side[:kept].tolist(), strict=True))
            if kept
            else {}
        )
        return StepResult(
            (r[0], r[1], r[2]),
            (r[3], r[4], r[5]),
            Forces(
                (r[6], r[7], r[8]),
                (r[9], r[10], r[11]),
                (r[12], r[13], r[14]),
                (r[15], r[16], r[17]),
                (r[18], r[19], r[20]),
            ),
            chose,
        )

    def step_neighbours(
        self,
        position: Vec3,
        velocity: Vec3,
        neighbours: Sequence[Neighbour],
        params: SwarmParams,
        sides: Mapping[int, int],
    ) -> StepResult:
        """:meth:`step` for a ``Neighbour`` list (in ascending id, as ``SwarmAgent`` hands
        them to ``flocking.swarm_step``)."""
        m = len(neighbours)
        if not m:
            empty = np.zeros((0, 3))
            return self.step(
                position, velocity, _INTS, empty, empty, np.zeros(0, bool), params, sides
            )
        return self.step(
            position,
            velocity,
            np.array([nb.uav_id for nb in neighbours], np.int64),
            np.array([nb.offset for nb in neighbours], np.float64),
            np.array([nb.velocity for nb in neighbours], np.float64),
            np.array([nb.stalled for nb in neighbours], np.bool_),
            params,
            sides,
        )
