"""MPC position tracker in the style of the MRS UAV system: one small QP per axis.

Three decoupled axis planners (``swarmnet.core.mpc_axis``: the condensed QP over the jerks,
solved exactly when no constraint binds, by warm-started OSQP otherwise) plan from the
tracker's reference state at the MPC rate; between solves the reference is propagated along
the plan (constant jerk per plan step, exact).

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

import math

import numpy as np

from swarmnet.core.flight_kernel import Floats, clipped_jerk, propagate_axis
from swarmnet.core.mpc_axis import AxisPlanner, PlannerFactory
from swarmnet.core.mpc_params import PRESETS, AxisLimits, MpcParams
from swarmnet.core.types import Vec3

__all__ = ["PRESETS", "AxisLimits", "AxisPlanner", "MpcParams", "MpcTracker", "PlannerFactory"]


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
        # The clipped jerks of plan segment _jerk_index: constant until the next solve, so
        # the 20 physics steps between solves look them up once (-1: not yet looked up).
        self._jerk_index = -1
        self._segment_jerk: Vec3 = (0.0, 0.0, 0.0)
        n = params.horizon_steps
        lz = vertical
        self._z_box = np.concatenate([np.full(n, lz.v_max), np.full(n, lz.a_max)])
        self._ones = np.ones(n)
        self._clip_va = tuple((lim.v_max, lim.a_max) for lim in self.limits)
        # The state-independent parts of the horizontal boxes (_horizontal_boxes), per step k.
        am, jm = horizontal.a_max, horizontal.j_max
        hold = 2.0 * am / jm
        times = self._planners[0].times
        self._ramp_down = 0.25 * am * np.maximum(times - hold, 0.0)
        self._jerk_down = 0.5 * jm * times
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
        return (x[0], y[0], z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]), self._current_jerk()

    def _current_jerk(self) -> Vec3:
        """The clipped jerk of every axis now (``_jerk`` at the current plan segment)."""
        index = int((self._plan_age + 1e-9) / self.params.step_s)
        if index == self._jerk_index:
            return self._segment_jerk
        jerk = (self._jerk(0, index), self._jerk(1, index), self._jerk(2, index))
        if index < self.params.horizon_steps:  # past the plan the braking law follows the state
            self._jerk_index, self._segment_jerk = index, jerk
        return jerk

    def _plan_index(self) -> int:
        # The 1e-9 guards against 0.19999.. landing in the previous segment by rounding.
        return int((self._plan_age + 1e-9) / self.params.step_s)

    def _jerk(self, axis: int, index: int) -> float:
        """The clipped jerk of the plan segment ``index`` (braking law past the plan's end)."""
        _, v, a = self._state[axis]
        return clipped_jerk(self._plans[axis], index, v, a, self.limits[axis].j_max)

    def _shares_and_caps(self, moving: bool) -> tuple[tuple[float, float], tuple[float, float]]:
        """The x and y shares of the direction to the aim, and the velocity caps before their
        floor: shared along that direction, or centred on a moving setpoint's velocity (see
        :meth:`_horizontal_boxes`; ``mpc_batch`` builds every tracker's boxes from these)."""
        vm = self.limits[0].v_max
        aim = self._aim()
        dx = aim[0] - self._state[0][0]
        dy = aim[1] - self._state[1][0]
        d = math.hypot(dx, dy)
        shares = (abs(dx) / d, abs(dy) / d) if d > 1e-3 else (math.sqrt(0.5), math.sqrt(0.5))
        caps = (shares[0] * vm, shares[1] * vm)
        w = self.goal_velocity
        if w is not None and moving:
            wx, wy = abs(w[0]), abs(w[1])
            # (wx + m)^2 + (wy + m)^2 = vm^2, m >= 0 since |w| <= vm (clipped in set_goal).
            half_sum = 0.5 * (wx + wy)
            m = -half_sum + math.sqrt(max(half_sum**2 - 0.5 * (wx * wx + wy * wy - vm * vm), 0.0))
            caps = (wx + m, wy + m)
        return shares, caps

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
        shares, caps = self._shares_and_caps(self._moving())
        hold = 2.0 * am / jm  # time to undo any acceleration and build up a deceleration
        v_relax, v_share, a_box = [], [], []
        for axis in (0, 1):
            _, v, a = self._state[axis]
            v, a = abs(v), abs(a)
            ramp = v + a * hold - self._ramp_down
            v_relax.append(np.minimum(ramp, vm))
            v_share.append(max(caps[axis], 0.1 * vm))
            a_lo = max(shares[axis], 0.5) * am
            a_box.append(np.minimum(np.maximum(a - self._jerk_down, a_lo), am))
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
        bz = self._z_box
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
                velocities = self._ones * w  # np.full(n, w), in one ufunc call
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
        self._jerk_index = -1
        return True

    def propagate(self, dt: float) -> None:
        """Advance the reference by ``dt`` along the plan (exact for constant jerk)."""
        jerk = self._current_jerk()  # each axis's braking law reads only its own state
        self._plan_age += dt
        self._command_age += dt
        dt2, dt3 = dt * dt / 2.0, dt * dt * dt / 6.0
        for s, j, (v_max, a_max) in zip(self._state, jerk, self._clip_va, strict=True):
            s[0], s[1], s[2] = propagate_axis(s[0], s[1], s[2], j, dt, dt2, dt3, v_max, a_max)

    def kernel_state(self) -> tuple[Floats, float, float]:
        """(reference (p, v, a) of x, y, z; plan age; command age) for
        ``swarmnet.core.flight_kernel.fly_steps``."""
        x, y, z = self._state
        return (
            (x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]),
            self._plan_age,
            self._command_age,
        )

    def set_kernel_state(self, ref: Floats, plan_age: float, command_age: float) -> None:
        """Take back what ``fly_steps`` propagated (the plans themselves are unchanged)."""
        self._state = [[ref[0], ref[1], ref[2]], [ref[3], ref[4], ref[5]],
                       [ref[6], ref[7], ref[8]]]  # fmt: skip
        self._plan_age, self._command_age = plan_age, command_age
        self._jerk_index = -1  # looked up again: the same jerks

    @property
    def plans(self) -> list[list[float]]:
        """The current plan's jerks per axis (x, y, z), one per plan step."""
        return self._plans
