"""Every UAV's MPC solve at once: ``MpcTracker.solve`` of N trackers in a few numpy calls.

A 9-UAV multirotor ``swarm sim`` re-plans 27 axes a loop; one by one, their numpy calls on
40-element vectors (~20 per axis, ~1 us each plus Python) cost more than the few OSQP solves
among them. Here the same arithmetic runs over the stacked axes: the boxes of every tracker
(``MpcTracker._horizontal_boxes``), the linear terms, the exact optimum ``-H^-1 q`` and its
check. Only the axes whose optimum leaves its box go to their own OSQP solver, one by one in
the trackers' order, as before.

Why the bits are the same: every elementwise operation is the one the tracker makes, in the
same order, on the same doubles (a ufunc gives each element what it gives a lone one); each
matrix product is ``np.matmul`` of a constant matrix with a stack of vectors, which numpy
does as one BLAS ``gemv`` per vector, the very call ``matrix @ vector`` makes
(``tests/property/test_mpc_batch.py`` holds the two paths equal bit for bit; the worlds'
``trajectory_sha256`` are unchanged). The scalar parts (the direction to the goal, the shares)
stay Python floats, as in the tracker (``math.hypot`` is not ``np.hypot``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swarmnet.core.mpc import MpcTracker
from swarmnet.core.mpc_axis import AxisPlanner

_ALL_ROWS = np.logical_and.reduce


def batchable(trackers: Sequence[MpcTracker]) -> bool:
    """Whether ``solve_all`` may stand for the trackers' own ``solve``: plain trackers whose
    planners are ``AxisPlanner`` with the exact optimum on, one set of parameters and limits."""
    if not trackers:
        return False
    first = trackers[0]
    if not first.params.exact_when_free:
        return False
    return all(
        type(t) is MpcTracker
        and t._planner is AxisPlanner
        and t.params == first.params
        and t.limits == first.limits
        for t in trackers
    )


def solve_all(trackers: Sequence[MpcTracker], out: np.ndarray | None = None) -> list[bool]:
    """``[t.solve() for t in trackers]``: the same plans, statuses and counters, bit for bit
    (``batchable(trackers)`` must hold). ``out`` (N, 3, horizon), if given, gets the new plan
    of each tracker that solved (the others' rows are left alone)."""
    first = trackers[0]
    n = first.params.horizon_steps
    # Per tracker and axis (row 3 * tracker + axis), the scalar inputs MpcTracker.solve
    # reads, as its Python floats: (p, v, a) with v and a clipped into the box, the goal, the
    # feed-forward velocity (0 unless moving), the command's age; per tracker |v|, |a| of x
    # and y as they are (the boxes' relaxation) and the boxes' scalars.
    moving = [t._moving() for t in trackers]
    axes_in: list[tuple[float, float, float, float, float, float]] = []  # p, v, a, goal, w, age
    skip: list[bool] = []
    per_tracker: list[tuple[float, ...]] = []  # |v|, |a| of x and y as they are; box scalars
    clip = [(lim.v_max, lim.a_max) for lim in first.limits]
    for t, now_moving in zip(trackers, moving, strict=True):
        t.solves += 1
        state = t._state
        target = t.setpoint
        w_now = t.goal_velocity if now_moving else None
        age = t._command_age
        goal = target if w_now is None else t.goal
        for axis in range(3):
            p, v, a = state[axis]
            vm, am = clip[axis]
            v = min(max(v, -vm), vm)
            a = min(max(a, -am), am)
            w = 0.0 if w_now is None else w_now[axis]
            axes_in.append((p, v, a, goal[axis], w, age))
            # At rest on a goal that does not move: the optimum is zero jerk.
            skip.append(
                w == 0.0 and abs(p - target[axis]) < 1e-6 and abs(v) < 1e-6 and abs(a) < 1e-6
            )
        (_, vx, ax), (_, vy, ay) = state[0], state[1]
        per_tracker.append((abs(vx), abs(ax), abs(vy), abs(ay), *_box_scalars(t, now_moving)))
    count = len(trackers)
    inputs = np.array(axes_in)
    tracker_inputs = np.array(per_tracker)
    boxes = np.empty((count, 3, 2 * n))
    boxes[:, 0], boxes[:, 1] = _horizontal_boxes(first, tracker_inputs)
    boxes[:, 2] = first._z_box
    q = np.empty((count * 3, n))
    plans = np.zeros((count * 3, n))
    exact = np.zeros(count * 3, bool)
    tracking = np.repeat(np.array(moving, bool), 3)
    j_max = np.array([lim.j_max for lim in first.limits] * count)
    flat = _Flat(inputs[:, 0:3], inputs[:, 3], inputs[:, 4], inputs[:, 5],
                 boxes.reshape(-1, 2 * n), j_max)  # fmt: skip
    solved_here = ~np.array(skip, bool)
    for kind in (False, True):
        rows = np.flatnonzero((tracking == kind) & solved_here)
        if rows.size:
            owner = trackers[int(rows[0]) // 3]
            planner = (owner._track_planners if kind else owner._planners)[0]
            _exact_plans(planner, kind, rows, flat, q, plans, exact)
    exact_rows = exact.tolist()
    results = []
    for i, t in enumerate(trackers):
        ok = True
        planners = t._track_planners if moving[i] else t._planners
        for axis in range(3):
            row = 3 * i + axis
            if skip[row]:
                continue
            planner = planners[axis]
            if exact_rows[row]:
                planner.last_status = "exact"
                continue
            plan = planner._solve_osqp(q[row], flat.starts[row], flat.boxes[row])
            if plan is None:
                ok = False
                break
            plans[row] = plan
        t.last_ok = ok
        if ok:
            if out is not None:
                out[i] = plans[3 * i : 3 * i + 3]
            t._plans = plans[3 * i : 3 * i + 3].tolist()
            t._plan_age = 0.0
            t._jerk_index = -1
        else:
            t.failures += 1
        results.append(ok)
    return results


@dataclass(frozen=True)
class _Flat:
    """The axes' inputs, one row per (tracker, axis): tracker * 3 + axis."""

    starts: np.ndarray
    goals: np.ndarray
    speeds: np.ndarray
    ages: np.ndarray
    boxes: np.ndarray
    j_max: np.ndarray


def _box_scalars(t: MpcTracker, moving: bool) -> tuple[float, float, float, float]:
    """The velocity shares of x and y floored at 0.1 v_max, then their acceleration floors,
    as ``MpcTracker._horizontal_boxes`` computes them, in Python floats."""
    lim = t.limits[0]
    vm, am = lim.v_max, lim.a_max
    shares, caps = t._shares_and_caps(moving)
    floor = 0.1 * vm
    return (max(caps[0], floor), max(caps[1], floor),
            max(shares[0], 0.5) * am, max(shares[1], 0.5) * am)  # fmt: skip


def _horizontal_boxes(t: MpcTracker, inputs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The x and y boxes (N, 2n) of ``MpcTracker._horizontal_boxes`` for every tracker, from
    ``inputs`` (N, 8): |v_x|, |a_x|, |v_y|, |a_y|, the two velocity shares, the two
    acceleration floors."""
    lim = t.limits[0]
    vm, am, jm = lim.v_max, lim.a_max, lim.j_max
    hold = 2.0 * am / jm
    v_relax, a_box = [], []
    for axis in (0, 1):
        v, a = inputs[:, 2 * axis : 2 * axis + 1], inputs[:, 2 * axis + 1 : 2 * axis + 2]
        ramp = v + a * hold - t._ramp_down
        v_relax.append(np.minimum(ramp, vm))
        a_lo = inputs[:, 6 + axis : 7 + axis]
        a_box.append(np.minimum(np.maximum(a - t._jerk_down, a_lo), am))
    vx = np.maximum(v_relax[0], inputs[:, 4:5])
    vy = np.maximum(v_relax[1], inputs[:, 5:6])
    vx = np.maximum(v_relax[0], np.minimum(vx, np.sqrt(np.maximum(vm * vm - vy * vy, 0.0))))
    vy = np.maximum(v_relax[1], np.minimum(vy, np.sqrt(np.maximum(vm * vm - vx * vx, 0.0))))
    return np.concatenate([vx, a_box[0]], axis=1), np.concatenate([vy, a_box[1]], axis=1)


def _exact_plans(
    planner: AxisPlanner,
    tracking: bool,
    rows: np.ndarray,
    flat: _Flat,
    q_out: np.ndarray,
    plans: np.ndarray,
    exact: np.ndarray,
) -> None:
    """The linear terms of the axes ``rows`` that share ``planner``'s weights (into
    ``q_out``), and their exact optimum where it lies in its box (into ``plans``, marked in
    ``exact``): ``AxisPlanner.solve`` / ``solve_tracking`` up to OSQP."""
    x = flat.starts[rows]
    goal = flat.goals[rows]
    if tracking:
        w = flat.speeds[rows][:, None]
        rel = x.copy()
        rel[:, 0] = x[:, 0] - goal
        offsets = w * (flat.ages[rows][:, None] + planner.times)
        velocities = np.ones(planner.times.size) * w
        q = (
            _apply(planner._fx, rel)
            - _apply(planner._fp, offsets)
            - _apply(planner._fv, velocities)
        )
    else:
        q = _apply(planner._fx, x) - planner._fr * goal[:, None]
    q_out[rows] = q
    u = _apply(planner._gain, q)
    ok = _ALL_ROWS(np.abs(u) <= flat.j_max[rows][:, None], axis=1)
    if ok.any():
        va = _apply(planner._rows_va, u) + _apply(planner._phi_va, x)
        ok &= _ALL_ROWS(np.abs(va) <= flat.boxes[rows], axis=1)
    done = rows[ok]
    plans[done] = u[ok]
    exact[done] = True


def _apply(matrix: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """``matrix @ v`` for each row ``v`` of ``vectors``: one gemv per row, as ``@`` makes."""
    return np.matmul(matrix, vectors[:, :, None])[:, :, 0]
