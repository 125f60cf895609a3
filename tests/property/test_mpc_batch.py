"""``mpc_batch.solve_all`` gives every tracker bit for bit what its own ``solve`` gives.

A UAV process re-plans its ``MpcTracker`` alone; the simulator re-plans every UAV's tracker in
one ``solve_all``. Two identical sets of trackers are driven through the same random commands
(goals with and without a velocity, a zero velocity, stale commands, states at and outside the
box's edge, at rest on the goal) and re-planned each way: every plan's bytes (a ``-0.0`` for a
``+0.0`` fails), every status, counter and plan age must agree. With ``max_iter = 1`` OSQP
fails, so the failure path (keep the old plan, leave the tracker's later axes alone) is
compared too.
"""

from __future__ import annotations

import struct
from dataclasses import replace

import numpy as np
import pytest
from conftest import SolverOutage

from swarmnet.core import mpc_batch
from swarmnet.core.mpc import PRESETS, MpcParams, MpcTracker


def bits(plans: list[list[float]]) -> bytes:
    flat = [j for axis in plans for j in axis]
    return struct.pack(f"{len(flat)}d", *flat)


def observed(t: MpcTracker) -> tuple[object, ...]:
    planners = [*t._planners, *t._track_planners]
    return (
        bits(t.plans), t.solves, t.failures, t.last_ok, t._plan_age, t._jerk_index,
        tuple(p.last_status for p in planners),
    )  # fmt: skip


def command(rng: np.random.Generator, t: MpcTracker, kind: int, base: np.ndarray) -> None:
    goal = tuple((base + rng.normal(0.0, 8.0, 3)).tolist())
    if kind == 0:
        t.set_goal(goal)
    elif kind == 1:
        t.set_goal(goal, (0.0, 0.0, 0.0))
    else:
        t.set_goal(goal, tuple(rng.normal(0.0, 2.5, 3).tolist()))


def reference(rng: np.random.Generator, t: MpcTracker, at_rest: bool) -> None:
    """A reference state as the flight kernel hands it back, sometimes a hair outside the box
    or exactly on the setpoint at rest."""
    if at_rest:
        p = t.setpoint
        ref = [p[0], 0.0, 0.0, p[1], 0.0, 0.0, p[2], 0.0, 0.0]
    else:
        ref = []
        for lim, centre in zip(t.limits, t.setpoint, strict=True):
            scale = 1.0 + 1e-9 if rng.random() < 0.2 else rng.uniform(0.0, 1.0)
            v = float(rng.choice([-1.0, 1.0])) * lim.v_max * scale
            a = float(rng.uniform(-lim.a_max, lim.a_max))
            ref += [centre + float(rng.normal(0.0, 10.0)), v, a]
    t.set_kernel_state(ref, float(rng.uniform(0.0, 0.3)), float(rng.uniform(0.0, 1.5)))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("preset", ["medium", "fast"])
@pytest.mark.parametrize("max_iter", [400, 1])
def test_solve_all_is_each_tracker_s_solve_bit_for_bit(
    seed: int, preset: str, max_iter: int
) -> None:
    rng = np.random.default_rng([seed, max_iter])
    params = replace(MpcParams(), max_iter=max_iter)
    horizontal, vertical = PRESETS[preset]
    count = 7
    starts = [tuple(rng.normal(0.0, 20.0, 3).tolist()) for _ in range(count)]
    alone = [MpcTracker(params, horizontal, vertical, s) for s in starts]
    batch = [MpcTracker(params, horizontal, vertical, s) for s in starts]
    assert mpc_batch.batchable(batch)
    statuses: set[str] = set()
    for _ in range(12):
        draws = [(int(rng.integers(0, 4)), rng.random() < 0.15) for _ in range(count)]
        state_seed = int(rng.integers(1 << 32))
        for group in (alone, batch):
            replay = np.random.default_rng(state_seed)
            for t, (kind, at_rest) in zip(group, draws, strict=True):
                if kind < 3 or not t.goal_velocity:  # kind 3: keep the last command
                    command(replay, t, min(kind, 2), np.array(t.goal))
                reference(replay, t, at_rest)
        solved_alone = [t.solve() for t in alone]
        solved_batch = mpc_batch.solve_all(batch)
        assert solved_alone == solved_batch
        for a, b in zip(alone, batch, strict=True):
            assert observed(a) == observed(b)
            statuses.update(p.last_status for p in (*a._planners, *a._track_planners))
        for group in (alone, batch):
            for t in group:
                t.propagate(0.05)
    assert "exact" in statuses
    if max_iter == 1:
        assert any(t.failures for t in alone)
    else:
        assert "solved" in statuses or "solved inaccurate" in statuses


def test_a_tracker_with_another_planner_or_no_exact_optimum_is_not_batched() -> None:
    horizontal, vertical = PRESETS["medium"]
    plain = MpcTracker(MpcParams(), horizontal, vertical, (0.0, 0.0, 1.0))
    outage = MpcTracker(
        MpcParams(), horizontal, vertical, (0.0, 0.0, 1.0), planner=SolverOutage().planner
    )
    admm = MpcTracker(replace(MpcParams(), exact_when_free=False), horizontal, vertical, (0, 0, 1))
    slow = MpcTracker(MpcParams(), *PRESETS["slow"], (0.0, 0.0, 1.0))
    assert mpc_batch.batchable([plain, plain])
    assert not mpc_batch.batchable([])
    assert not mpc_batch.batchable([plain, outage])
    assert not mpc_batch.batchable([admm])
    assert not mpc_batch.batchable([plain, slow])
