"""MPC position tracker in the style of the MRS UAV system: one small QP per axis.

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

With a velocity feed-forward (``set_goal(goal, velocity)``) the reference is the moving point
``goal + velocity * tau`` with reference velocity ``velocity`` over the whole horizon, tracked
by a second solver per axis with its own weights (``track_weight_*``); the linear term then
carries the reference positions and velocities, P and A stay constant. A command older than
``feedforward_timeout_s`` is held where its point got to.

The plan starts from the tracker's own reference state, not the measured one (as MRS does):
the reference is then continuous, always within the limits, and the controller absorbs the
tracking error. Every solve's status is checked; on failure the shifted previous plan is used,
and when that runs out a stable braking law takes over. The applied jerk is always clipped.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from swarmnet.core.types import Vec3


@dataclass(frozen=True)
class AxisLimits:
    """Box limits on one axis: |v| <= v_max, |a| <= a_max, |jerk| <= j_max."""

    v_max: float
    a_max: float
    j_max: float

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "j_max"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")


# (horizontal, vertical) limits. Horizontal values are the MRS presets. Vertical speed is
# lower for medium/fast: descending faster than ~2-3 m/s through the own downwash risks the
# vortex ring state, and climbing fast eats the thrust margin the attitude loop needs.
PRESETS: dict[str, tuple[AxisLimits, AxisLimits]] = {
    "slow": (AxisLimits(1.0, 1.0, 20.0), AxisLimits(1.0, 1.0, 20.0)),
    "medium": (AxisLimits(4.0, 2.0, 40.0), AxisLimits(2.0, 2.0, 40.0)),
    "fast": (AxisLimits(8.0, 4.0, 60.0), AxisLimits(3.0, 3.0, 60.0)),
}


@dataclass(frozen=True)
class MpcParams:
    """Horizon, weights and solver settings (limits come from the preset)."""

    horizon_steps: int = 40
    step_s: float = 0.2
    weight_position: float = 1.0
    weight_velocity: float = 0.5
    weight_acceleration: float = 0.2
    weight_jerk: float = 0.005
    eps: float = 1e-3  # OSQP absolute and relative tolerance
    max_iter: int = 400
    # Weights when tracking a moving setpoint (set_goal with a velocity). The reference is
    # extrapolated at constant velocity, so a setpoint that turns or slows is followed only
    # through the position error; a small acceleration weight lets that error stay small.
    track_weight_position: float = 10.0
    track_weight_velocity: float = 1.0
    track_weight_acceleration: float = 0.02
    track_weight_jerk: float = 0.002
    # A velocity command moves its setpoint for this long, then the point reached is held:
    # a stale command (no refresh, e.g. a stalled swarm loop) cannot carry the UAV further
    # than velocity * timeout plus the braking distance. 1 s = 9 missed 10 Hz loops.
    feedforward_timeout_s: float = 1.0
    # When no constraint binds, the plan is the QP's exact optimum -H^-1 q (one 40 x 40
    # product), and OSQP is asked only when it would leave the box (about one solve in ten
    # on the worlds): ADMM to eps costs ~0.2 ms an axis and stops short of the optimum.
    exact_when_free: bool = True

    def __post_init__(self) -> None:
        if self.horizon_steps < 2:
            raise ValueError(f"horizon_steps: must be >= 2, got {self.horizon_steps}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter: must be >= 1, got {self.max_iter}")
        for name in (
            "step_s", "weight_position", "weight_jerk", "eps",
            "track_weight_position", "track_weight_jerk",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        for name in (
            "weight_velocity", "weight_acceleration", "track_weight_velocity",
            "track_weight_acceleration", "feedforward_timeout_s",
        ):  # fmt: skip
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be >= 0, got {value}")


_USABLE = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


@dataclass(frozen=True, eq=False)
class _Condensed:
    """The constant matrices of one axis's condensed QP (shared by every UAV's planner)."""

    hess_upper: sp.csc_matrix
    constraints: sp.csc_matrix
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
        hess_upper=sp.csc_matrix(np.triu(hess)),
        constraints=sp.csc_matrix(np.vstack([rows_va, np.eye(n)])),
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
        qp_ = _condensed(n, params.step_s, weights)
        self._fx, self._fr, self._fp, self._fv = qp_.fx, qp_.fr, qp_.fp, qp_.fv
        self._phi_va = qp_.phi_va
        self._gain, self._rows_va = qp_.gain, qp_.rows_va
        self._exact = params.exact_when_free
        self._u_box = np.full(n, limits.j_max)
        self.times = qp_.times  # time of each constrained state, s
        box = np.concatenate([np.full(n, limits.v_max), np.full(n, limits.a_max)])
        lower, upper = self._bounds(np.zeros(3), box)
        self._solver = osqp.OSQP()
        self._solver.setup(
            qp_.hess_upper, np.zeros(n), qp_.constraints, lower, upper,
            eps_abs=params.eps, eps_rel=params.eps, max_iter=params.max_iter,
            warm_starting=True, polishing=False, verbose=False, check_termination=5,
        )  # fmt: skip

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
            free = self._phi_va @ x
            u = self._gain @ q
            va = self._rows_va @ u + free
            if (
                np.all(np.abs(va) <= box)
                and np.all(np.abs(u) <= self._u_box)
                and np.all(np.isfinite(u))
            ):
                self.last_status = "exact"
                return u.tolist()
        lower, upper = self._bounds(x, box)
        self._solver.update(q=q, l=lower, u=upper)
        result = self._solver.solve(raise_error=False)
        self.last_status = str(result.info.status)
        # "Solved inaccurate" (tolerance not met within max_iter, typically with a constraint
        # active to within eps) is still a usable plan: the jerk is clipped when applied and
        # the reference state is kept inside the box. Anything else is a failure.
        if result.info.status_val not in _USABLE:
            return None
        sol = result.x
        if sol is None or not np.all(np.isfinite(sol)):
            return None
        return [float(j) for j in sol]


PlannerFactory = Callable[
    [MpcParams, AxisLimits, "tuple[float, float, float, float] | None"], AxisPlanner
]
"""Makes an axis planner (``AxisPlanner`` itself; tests hand in one whose solver fails)."""


class MpcTracker:
    """Three decoupled axis planners plus the reference state they propagate.

    ``solve()`` re-plans from the current reference; ``propagate(dt)`` integrates the plan
    (exactly: jerk is constant within each plan step) so the controller gets a fresh
    ``(position, velocity, acceleration)`` every physics step.
    """

    def __init__(
        self,
        params: MpcParams,
        horizontal: AxisLimits,
        vertical: AxisLimits,
        start: Vec3,
        *,
        planner: PlannerFactory = AxisPlanner,
    ) -> None:
        self.params = params
        self.limits = (horizontal, horizontal, vertical)
        self._planner = planner
        self._planners = [planner(params, lim, None) for lim in self.limits]
        self._track_planners: list[AxisPlanner] = []  # set up on the first velocity command
        self.goal: Vec3 = start
        self.goal_velocity: Vec3 | None = None  # feed-forward in use (clipped), m/s
        self._command_age = 0.0  # seconds since the last set_goal
        # Reference state per axis: [p, v, a]
        self._state = [[float(start[i]), 0.0, 0.0] for i in range(3)]
        self._plans: list[list[float]] = [[0.0] * params.horizon_steps for _ in range(3)]
        self._plan_age = 0.0  # seconds since the current plan started
        self.solves = 0
        self.failures = 0
        self.last_ok = True

    def set_goal(self, goal: Vec3, velocity: Vec3 | None = None) -> None:
        """The position to reach and hold; used from the next solve on.

        With a ``velocity`` (m/s, world frame) the setpoint moves instead: the reference over
        the horizon is ``goal + velocity * tau`` (``tau`` from this call) with reference
        velocity ``velocity``, tracked with the ``track_weight_*`` weights. The velocity is
        clipped to the preset (horizontal norm, vertical component) so the reference is one
        the limits let the plan follow. After ``feedforward_timeout_s`` without a new call the
        point reached, ``goal + velocity * timeout``, is held.
        """
        self.goal = (float(goal[0]), float(goal[1]), float(goal[2]))
        self._command_age = 0.0
        if velocity is None:
            self.goal_velocity = None
            return
        vx, vy, vz = float(velocity[0]), float(velocity[1]), float(velocity[2])
        vm, vzm = self.limits[0].v_max, self.limits[2].v_max
        speed = math.hypot(vx, vy)
        if speed > vm:
            vx, vy = vx * vm / speed, vy * vm / speed
        self.goal_velocity = (vx, vy, min(max(vz, -vzm), vzm))
        if not self._track_planners:
            p = self.params
            weights = (p.track_weight_position, p.track_weight_velocity,
                       p.track_weight_acceleration, p.track_weight_jerk)  # fmt: skip
            self._track_planners = [self._planner(p, lim, weights) for lim in self.limits]

    @property
    def setpoint(self) -> Vec3:
        """The point tracked now: the goal, moved along the feed-forward velocity (if any)."""
        w = self.goal_velocity
        if w is None:
            return self.goal
        tau = min(self._command_age, self.params.feedforward_timeout_s)
        g = self.goal
        return (g[0] + w[0] * tau, g[1] + w[1] * tau, g[2] + w[2] * tau)

    def _moving(self) -> bool:
        """Whether the reference over the horizon moves: a non-zero velocity command that has
        not timed out. A setpoint at rest is held with the hold weights (better damped)."""
        w = self.goal_velocity
        return (
            w is not None
            and w != (0.0, 0.0, 0.0)
            and self._command_age < self.params.feedforward_timeout_s
        )

    def _aim(self) -> Vec3:
        """Where the reference is headed: the goal, the held point, or for a moving setpoint
        its position at the end of the horizon (so the direction is that of travel)."""
        w = self.goal_velocity
        if w is None or not self._moving():
            return self.setpoint  # the goal itself without feed-forward
        tau = self._command_age + self.params.horizon_steps * self.params.step_s
        g = self.goal
        return (g[0] + w[0] * tau, g[1] + w[1] * tau, g[2] + w[2] * tau)

    @property
    def reference(self) -> tuple[Vec3, Vec3, Vec3, Vec3]:
        """Reference ``(position, velocity, acceleration, jerk)`` at the current time."""
        x, y, z = self._state
        index = self._plan_index()
        jerk = (self._jerk(0, index), self._jerk(1, index), self._jerk(2, index))
        return (x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]), jerk

    def _plan_index(self) -> int:
        # The 1e-9 guards against 0.19999.. landing in the previous segment by rounding.
        return int((self._plan_age + 1e-9) / self.params.step_s)

    def _jerk(self, axis: int, index: int) -> float:
        """The clipped jerk of the plan segment ``index`` (braking law past the plan's end)."""
        lim = self.limits[axis]
        plan = self._plans[axis]
        if index < len(plan):
            j = plan[index]
        else:
            # Plan exhausted (many failures in a row): brake, v'' = -4 v' - 4 v.
            _, v, a = self._state[axis]
            j = -4.0 * a - 4.0 * v
        return min(max(j, -lim.j_max), lim.j_max)

    def _horizontal_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """Velocity/acceleration bounds for x and y that keep the horizontal *norm* in limits.

        Per-axis boxes alone allow sqrt(2) v_max on a diagonal. So the boxes are shared out
        along the direction to the goal (with a floor, so no axis is frozen), and relaxed near
        the start where the current state is outside them: the relaxation decays at a rate the
        jerk and acceleration limits can follow, which keeps the QP feasible.

        For a moving setpoint the velocity boxes are instead centred on its velocity ``w``:
        ``(|w_x| + m, |w_y| + m)`` with the equal margin ``m`` that puts the corner on the
        v_max circle. Shared along the direction of travel, the across-track box of a nearly
        axis-aligned course would be the 0.1 v_max floor, too little to follow a turn.
        """
        lim = self.limits[0]
        vm, am, jm = lim.v_max, lim.a_max, lim.j_max
        times = self._planners[0].times
        aim = self._aim()
        dx = aim[0] - self._state[0][0]
        dy = aim[1] - self._state[1][0]
        d = math.hypot(dx, dy)
        shares = (abs(dx) / d, abs(dy) / d) if d > 1e-3 else (math.sqrt(0.5), math.sqrt(0.5))
        caps = (shares[0] * vm, shares[1] * vm)
        w = self.goal_velocity
        if w is not None and self._moving():
            wx, wy = abs(w[0]), abs(w[1])
            # (wx + m)^2 + (wy + m)^2 = vm^2, m >= 0 since |w| <= vm (clipped in set_goal).
            half_sum = 0.5 * (wx + wy)
            m = -half_sum + math.sqrt(max(half_sum**2 - 0.5 * (wx * wx + wy * wy - vm * vm), 0.0))
            caps = (wx + m, wy + m)
        hold = 2.0 * am / jm  # time to undo any acceleration and build up a deceleration
        v_relax, v_share, a_box = [], [], []
        for axis in (0, 1):
            _, v, a = self._state[axis]
            v, a = abs(v), abs(a)
            ramp = v + a * hold - 0.25 * am * np.maximum(times - hold, 0.0)
            v_relax.append(np.minimum(ramp, vm))
            v_share.append(max(caps[axis], 0.1 * vm))
            a_lo = max(shares[axis], 0.5) * am
            a_box.append(np.clip(a - 0.5 * jm * times, a_lo, am))
        vx = np.maximum(v_relax[0], v_share[0])
        vy = np.maximum(v_relax[1], v_share[1])
        # Where both are large, give the axis that is not being relaxed what the norm leaves.
        vx = np.maximum(v_relax[0], np.minimum(vx, np.sqrt(np.maximum(vm * vm - vy * vy, 0.0))))
        vy = np.maximum(v_relax[1], np.minimum(vy, np.sqrt(np.maximum(vm * vm - vx * vx, 0.0))))
        return np.concatenate([vx, a_box[0]]), np.concatenate([vy, a_box[1]])

    def solve(self) -> bool:
        """Re-plan all axes from the current reference; keeps the shifted old plan on failure."""
        self.solves += 1
        plans: list[list[float]] = []
        bx, by = self._horizontal_boxes()
        n = self.params.horizon_steps
        lz = self.limits[2]
        bz = np.concatenate([np.full(n, lz.v_max), np.full(n, lz.a_max)])
        feedforward, moving = self.goal_velocity, self._moving()
        target = self.setpoint  # the goal, or where a stopped/stale setpoint is held
        for axis in range(3):
            lim = self.limits[axis]
            p, v, a = self._state[axis]
            # Clip the start into the box: inter-sample motion may have left it by a hair,
            # and an infeasible start would make every later solve fail.
            v = min(max(v, -lim.v_max), lim.v_max)
            a = min(max(a, -lim.a_max), lim.a_max)
            box = (bx, by, bz)[axis]
            w = 0.0 if feedforward is None or not moving else feedforward[axis]
            goal = target[axis]
            if w == 0.0 and abs(p - goal) < 1e-6 and abs(v) < 1e-6 and abs(a) < 1e-6:
                # At rest on a goal that does not move, the optimum is exactly zero jerk:
                # skip OSQP (the z axis of a planar swarm lives here).
                plans.append([0.0] * len(self._plans[axis]))
                continue
            if moving and feedforward is not None:
                planner = self._track_planners[axis]
                offsets = w * (self._command_age + planner.times)
                velocities = np.full(n, w)
                plan = planner.solve_tracking((p, v, a), self.goal[axis], offsets, velocities, box)
            else:
                plan = self._planners[axis].solve((p, v, a), goal, box)
            if plan is None:
                break
            plans.append(plan)
        self.last_ok = len(plans) == 3
        if not self.last_ok:
            self.failures += 1
            return False
        self._plans = plans
        self._plan_age = 0.0
        return True

    def propagate(self, dt: float) -> None:
        """Advance the reference by ``dt`` along the plan (exact for constant jerk)."""
        index = self._plan_index()
        self._plan_age += dt
        self._command_age += dt
        dt2, dt3 = dt * dt / 2.0, dt * dt * dt / 6.0
        for axis in range(3):
            lim = self.limits[axis]
            j = self._jerk(axis, index)
            s = self._state[axis]
            p, v, a = s
            s[0] = p + v * dt + a * dt2 + j * dt3
            s[1] = min(max(v + a * dt + j * dt2, -lim.v_max), lim.v_max)
            s[2] = min(max(a + j * dt, -lim.a_max), lim.a_max)
