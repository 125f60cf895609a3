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
started from the previous solution.

The plan starts from the tracker's own reference state, not the measured one (as MRS does):
the reference is then continuous, always within the limits, and the controller absorbs the
tracking error. Every solve's status is checked; on failure the shifted previous plan is used,
and when that runs out a stable braking law takes over. The applied jerk is always clipped.
"""

from __future__ import annotations

import math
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

    def __post_init__(self) -> None:
        if self.horizon_steps < 2:
            raise ValueError(f"horizon_steps: must be >= 2, got {self.horizon_steps}")
        if self.max_iter < 1:
            raise ValueError(f"max_iter: must be >= 1, got {self.max_iter}")
        for name in ("step_s", "weight_position", "weight_jerk", "eps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        for name in ("weight_velocity", "weight_acceleration"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be >= 0, got {value}")


_USABLE = (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)


class AxisPlanner:
    """The condensed QP of one axis with its own warm-started OSQP solver."""

    def __init__(self, params: MpcParams, limits: AxisLimits) -> None:
        n, dt = params.horizon_steps, params.step_s
        self.limits = limits
        self.last_status = "unsolved"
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
        qp, qv, qa = params.weight_position, params.weight_velocity, params.weight_acceleration
        hess = 2.0 * (qp * gp.T @ gp + qv * gv.T @ gv + qa * ga.T @ ga)
        hess += 2.0 * params.weight_jerk * np.eye(n)
        # q = fx @ x0 - fr * goal (the goal is held constant over the horizon).
        self._fx = 2.0 * (qp * gp.T @ phi[:, 0, :] + qv * gv.T @ phi[:, 1, :]
                          + qa * ga.T @ phi[:, 2, :])  # fmt: skip
        self._fr = 2.0 * qp * gp.sum(axis=0)
        self._phi_va = np.vstack([phi[:, 1, :], phi[:, 2, :]])
        self._u_box = np.full(n, limits.j_max)
        self.times = dt * np.arange(1, n + 1)  # time of each constrained state, s
        constraints = sp.csc_matrix(np.vstack([gv, ga, np.eye(n)]))
        box = np.concatenate([np.full(n, limits.v_max), np.full(n, limits.a_max)])
        lower, upper = self._bounds(np.zeros(3), box)
        self._solver = osqp.OSQP()
        self._solver.setup(
            sp.csc_matrix(np.triu(hess)), np.zeros(n), constraints, lower, upper,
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
        """Optimal jerks from ``x0 = (p, v, a)``, or None if the solver did not succeed.

        ``box`` holds the N velocity bounds then the N acceleration bounds (symmetric).
        """
        x = np.array(x0)
        lower, upper = self._bounds(x, box)
        self._solver.update(q=self._fx @ x - self._fr * goal, l=lower, u=upper)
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


class MpcTracker:
    """Three decoupled axis planners plus the reference state they propagate.

    ``solve()`` re-plans from the current reference; ``propagate(dt)`` integrates the plan
    (exactly: jerk is constant within each plan step) so the controller gets a fresh
    ``(position, velocity, acceleration)`` every physics step.
    """

    def __init__(
        self, params: MpcParams, horizontal: AxisLimits, vertical: AxisLimits, start: Vec3
    ) -> None:
        self.params = params
        self.limits = (horizontal, horizontal, vertical)
        self._planners = [AxisPlanner(params, lim) for lim in self.limits]
        self.goal: Vec3 = start
        # Reference state per axis: [p, v, a]
        self._state = [[float(start[i]), 0.0, 0.0] for i in range(3)]
        self._plans: list[list[float]] = [[0.0] * params.horizon_steps for _ in range(3)]
        self._plan_age = 0.0  # seconds since the current plan started
        self._inject = 0
        self.solves = 0
        self.failures = 0
        self.last_ok = True

    def inject_failures(self, count: int) -> None:
        """Make the next ``count`` solves fail as if OSQP had not converged (for tests)."""
        self._inject = max(0, int(count))

    def set_goal(self, goal: Vec3) -> None:
        """The position to reach and hold; used from the next solve on."""
        self.goal = (float(goal[0]), float(goal[1]), float(goal[2]))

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
        """
        lim = self.limits[0]
        vm, am, jm = lim.v_max, lim.a_max, lim.j_max
        times = self._planners[0].times
        dx = self.goal[0] - self._state[0][0]
        dy = self.goal[1] - self._state[1][0]
        d = math.hypot(dx, dy)
        shares = (abs(dx) / d, abs(dy) / d) if d > 1e-3 else (math.sqrt(0.5), math.sqrt(0.5))
        hold = 2.0 * am / jm  # time to undo any acceleration and build up a deceleration
        v_relax, v_share, a_box = [], [], []
        for axis in (0, 1):
            _, v, a = self._state[axis]
            v, a = abs(v), abs(a)
            ramp = v + a * hold - 0.25 * am * np.maximum(times - hold, 0.0)
            v_relax.append(np.minimum(ramp, vm))
            v_share.append(max(shares[axis], 0.1) * vm)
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
        if self._inject > 0:
            self._inject -= 1
        else:
            bx, by = self._horizontal_boxes()
            n = self.params.horizon_steps
            lz = self.limits[2]
            bz = np.concatenate([np.full(n, lz.v_max), np.full(n, lz.a_max)])
            for axis, planner in enumerate(self._planners):
                lim = self.limits[axis]
                p, v, a = self._state[axis]
                # Clip the start into the box: inter-sample motion may have left it by a hair,
                # and an infeasible start would make every later solve fail.
                v = min(max(v, -lim.v_max), lim.v_max)
                a = min(max(a, -lim.a_max), lim.a_max)
                goal = self.goal[axis]
                if abs(p - goal) < 1e-6 and abs(v) < 1e-6 and abs(a) < 1e-6:
                    # At rest on the goal the optimum is exactly zero jerk: skip OSQP (the
                    # z axis of a planar swarm lives here).
                    plans.append([0.0] * len(self._plans[axis]))
                    continue
                plan = planner.solve((p, v, a), goal, (bx, by, bz)[axis])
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
        dt2, dt3 = dt * dt / 2.0, dt * dt * dt / 6.0
        for axis in range(3):
            lim = self.limits[axis]
            j = self._jerk(axis, index)
            s = self._state[axis]
            p, v, a = s
            s[0] = p + v * dt + a * dt2 + j * dt3
            s[1] = min(max(v + a * dt + j * dt2, -lim.v_max), lim.v_max)
            s[2] = min(max(a + j * dt, -lim.a_max), lim.a_max)
