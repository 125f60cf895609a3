"""One axis of the MPC tracker: a condensed QP over the horizon's jerks, set up once.

Each axis is a triple integrator ``x = (p, v, a)`` driven by piecewise-constant *jerk* over a
horizon of ``N`` steps of ``dt`` (default 40 x 0.2 s). Jerk input (not acceleration input)
because the SE(3) controller turns acceleration into attitude: a jerk-limited plan has a
continuous acceleration, hence a continuous attitude reference, and the jerk limit becomes a
plain box on the decision variables.

Condensed QP over the N jerks ``u``: the stacked states are ``Phi x0 + Gamma u``, the cost is
``sum qp (p_k - goal)^2 + qv v_k^2 + qa a_k^2 + qj u_k^2`` and the constraints are boxes on
``v_k``, ``a_k`` (rows of Gamma) and ``u_k`` (identity rows). P and A never change, so each
axis owns one OSQP solver set up once; a solve updates only ``q``, ``l``, ``u`` and is warm
started from the previous solution. When the unconstrained optimum ``-P^-1 q`` already lies
inside the boxes it is the QP's solution, exactly, and OSQP is not asked at all
(``MpcParams.exact_when_free``); the matrices are built once per weight set for every UAV.
For a moving reference (``solve_tracking``) the linear term carries the reference positions
and velocities; P and A stay constant.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swarmnet.core import mpc_osqp
from swarmnet.core.mpc_params import AxisLimits, MpcParams
from swarmnet.core.types import Vec3

if TYPE_CHECKING:
    from types import ModuleType

# OSQP's extension is loaded when the first planner is made (a multirotor's start), not
# when this module is imported: a run can import it without solving a QP. It is driven
# directly (``mpc_osqp``): the osqp package's own layer would import scipy.sparse and
# jinja2 (~50 ms of `swarm sim`'s start-up) for what are small dense matrices.
_ALL = np.logical_and.reduce


@dataclass(frozen=True, eq=False)
class _Condensed:
    """The constant matrices of one axis's condensed QP (shared by every UAV's planner)."""

    hess_upper: mpc_osqp.Csc
    constraints: mpc_osqp.Csc
    fx: np.ndarray
    fr: np.ndarray
    fp: np.ndarray
    fv: np.ndarray
    phi_va: np.ndarray
    gain: np.ndarray
    """-H^-1: the unconstrained optimum is ``gain @ q``."""
    rows_va: np.ndarray
    """The velocity and acceleration rows of the constraint matrix (the rest is identity)."""
    times: np.ndarray


@functools.lru_cache(maxsize=16)
def _condensed(n: int, dt: float, weights: tuple[float, float, float, float]) -> _Condensed:
    a = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    phi = np.zeros((n, 3, 3))  # phi[k] = A^(k+1): state k+1 from x0
    gamma = np.zeros((n, 3, n))  # gamma[k, :, j]: state k+1 from jerk j
    power = np.eye(3)
    for k in range(n):
        power = a @ power
        phi[k] = power
    for k in range(n):
        col = b.copy()
        for j in range(k, n):
            gamma[j, :, k] = col
            col = a @ col
    gp, gv, ga = gamma[:, 0, :], gamma[:, 1, :], gamma[:, 2, :]
    qp, qv, qa, qj = weights
    hess = 2.0 * (qp * gp.T @ gp + qv * gv.T @ gv + qa * ga.T @ ga)
    hess += 2.0 * qj * np.eye(n)
    # For a moving reference (positions g + r_k, velocities w_k) instead:
    # q = fx @ (p - g, v, a) - fp @ r - fv @ w. Positions relative to the goal g keep the
    # numbers small however far from the origin the UAV flies (fx's p column is fr).
    rows_va = np.vstack([gv, ga])
    return _Condensed(
        hess_upper=mpc_osqp.Csc.from_dense(np.triu(hess)),
        constraints=mpc_osqp.Csc.from_dense(np.vstack([rows_va, np.eye(n)])),
        # q = fx @ x0 - fr * goal (the goal is held constant over the horizon).
        fx=2.0
        * (
            qp * gp.T @ phi[:, 0, :] + qv * gv.T @ phi[:, 1, :] + qa * ga.T @ phi[:, 2, :]
        ),  # fmt: skip
        fr=2.0 * qp * gp.sum(axis=0),
        fp=2.0 * qp * gp.T,
        fv=2.0 * qv * gv.T,
        phi_va=np.vstack([phi[:, 1, :], phi[:, 2, :]]),
        gain=-np.linalg.inv(hess),
        rows_va=rows_va,
        times=dt * np.arange(1, n + 1),
    )


class AxisPlanner:
    """The condensed QP of one axis with its own warm-started OSQP solver.

    ``weights`` are (position, velocity, acceleration, jerk); default: the hold weights.
    """

    def __init__(
        self,
        params: MpcParams,
        limits: AxisLimits,
        weights: tuple[float, float, float, float] | None = None,
    ) -> None:
        n = params.horizon_steps
        self.limits = limits
        self.last_status = "unsolved"
        if weights is None:
            weights = (params.weight_position, params.weight_velocity,
                       params.weight_acceleration, params.weight_jerk)  # fmt: skip
        self._weights = weights
        qp_ = _condensed(n, params.step_s, weights)
        self._fx, self._fr, self._fp, self._fv = qp_.fx, qp_.fr, qp_.fp, qp_.fv
        self._phi_va = qp_.phi_va
        self._gain, self._rows_va = qp_.gain, qp_.rows_va
        self._exact = params.exact_when_free
        self._u_box = np.full(n, limits.j_max)
        self._j_max = float(limits.j_max)
        self.times = qp_.times  # time of each constrained state, s
        self._qp, self._params = qp_, params
        self._settings: dict[str, float | int | bool] = {
            "eps_abs": params.eps, "eps_rel": params.eps, "max_iter": params.max_iter,
            "warm_starting": True, "polishing": False, "verbose": False,
            "check_termination": 5,
        }  # fmt: skip
        # Loaded with the first planner, not at its first solve: a realtime UAV process must
        # not pay the import inside a loop.
        self._ext = _solver_module()
        self._solver: _Solver | None = None  # set up when first needed (see _osqp)
        if not self._exact:
            self._osqp()

    def _osqp(self) -> _Solver:
        """The axis's OSQP solver, set up on first use: with the exact optimum most planners
        never need it (a 9-UAV run set up 54 and used a few). Setting it up just before its
        first solve rather than at construction gives the same solves, bit for bit: nothing
        touches a solver between its setup and its first update."""
        if self._solver is None:
            qp_, n = self._qp, self._params.horizon_steps
            box = np.concatenate([np.full(n, self.limits.v_max), np.full(n, self.limits.a_max)])
            lower, upper = self._bounds(np.zeros(3), box)
            # The built-in algebra, always: a run's bits must not depend on which of OSQP's
            # CUDA and MKL back-ends happen to be installed.
            settings = self._settings
            q0 = np.zeros(n)
            if self._ext is not None:
                self._solver = mpc_osqp.BuiltinSolver(
                    self._ext, qp_.hess_upper, q0, qp_.constraints, lower, upper, settings
                )
            else:
                self._solver = _PackageSolver(qp_, q0, lower, upper, settings)
        return self._solver

    def _bounds(self, x0: np.ndarray, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        free = self._phi_va @ x0
        return (
            np.concatenate([-box - free, -self._u_box]),
            np.concatenate([box - free, self._u_box]),
        )

    def solve(self, x0: Vec3, goal: float, box: np.ndarray) -> list[float] | None:
        """Optimal jerks from ``x0 = (p, v, a)`` to reach and hold ``goal``, or None if the
        solver did not succeed.

        ``box`` holds the N velocity bounds then the N acceleration bounds (symmetric).
        """
        x = np.array(x0)
        return self._solve(self._fx @ x - self._fr * goal, x, box)

    def solve_tracking(
        self, x0: Vec3, goal: float, offsets: np.ndarray, velocities: np.ndarray, box: np.ndarray
    ) -> list[float] | None:
        """Like :meth:`solve`, but tracking a moving reference: position ``goal + offsets[k]``
        and velocity ``velocities[k]`` at the k-th constrained state (time ``times[k]``)."""
        x = np.array(x0)
        rel = np.array((x0[0] - goal, x0[1], x0[2]))
        return self._solve(self._fx @ rel - self._fp @ offsets - self._fv @ velocities, x, box)

    def _solve(self, q: np.ndarray, x: np.ndarray, box: np.ndarray) -> list[float] | None:
        if self._exact:
            u = self._gain @ q
            # The jerk box first (a NaN or an inf fails it too: j_max is finite), and the
            # velocity/acceleration rows only if it holds: the same verdict in fewer calls.
            # (logical_and.reduce: all() without the Python-level wrapper of ndarray.all.)
            if _ALL(np.abs(u) <= self._j_max):
                va = self._rows_va @ u + self._phi_va @ x
                if _ALL(np.abs(va) <= box):
                    self.last_status = "exact"
                    return u.tolist()
        return self._solve_osqp(q, x, box)

    def _solve_osqp(self, q: np.ndarray, x: np.ndarray, box: np.ndarray) -> list[float] | None:
        """The plan from OSQP (warm started), or None if it did not succeed."""
        lower, upper = self._bounds(x, box)
        solver = self._osqp()
        solver.update(q, lower, upper)
        status, self.last_status, sol = solver.solve()
        # "Solved inaccurate" (tolerance not met within max_iter, typically with a constraint
        # active to within eps) is still a usable plan: the jerk is clipped when applied and
        # the reference state is kept inside the box. Anything else is a failure.
        if status not in _USABLE:
            return None
        if sol is None or not np.all(np.isfinite(sol)):
            return None
        return sol.tolist()  # the same Python floats as float(j) for each j


_USABLE = (1, 2)
"""OSQP's status values of a usable solution: solved, solved inaccurate (osqp_status_type;
``mpc_osqp.solved_statuses`` reads them from the extension, a test holds them equal)."""


@functools.cache
def _solver_module() -> ModuleType | None:
    """OSQP's built-in extension loaded alone, or None: ``osqp.OSQP`` then (same numbers)."""
    return mpc_osqp.extension()


class _PackageSolver:
    """``osqp.OSQP`` behind ``mpc_osqp.BuiltinSolver``'s three calls (the fallback)."""

    def __init__(
        self,
        qp_: _Condensed,
        q: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        settings: dict[str, float | int | bool],
    ) -> None:
        import osqp
        import scipy.sparse as sparse

        def csc(m: mpc_osqp.Csc) -> sparse.csc_matrix:
            return sparse.csc_matrix((m.data, m.indices, m.indptr), shape=m.shape)

        self._solver = osqp.OSQP(algebra="builtin")
        self._solver.setup(csc(qp_.hess_upper), q, csc(qp_.constraints), lower, upper, **settings)

    def update(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        self._solver.update(q=q, l=lower, u=upper)

    def solve(self) -> tuple[int, str, np.ndarray]:
        result = self._solver.solve(raise_error=False)
        return int(result.info.status_val), str(result.info.status), result.x


_Solver = mpc_osqp.BuiltinSolver | _PackageSolver


PlannerFactory = Callable[
    [MpcParams, AxisLimits, "tuple[float, float, float, float] | None"], AxisPlanner
]
"""Makes an axis planner (``AxisPlanner`` itself; tests hand in one whose solver fails)."""
