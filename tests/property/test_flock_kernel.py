"""Algorithm 1's kernel, interpreted and compiled, is ``flocking.swarm_step`` bit for bit.

Four executions of one step compared on the bytes of every float (target, velocity and the
five forces) and on the sides chosen: the scalar ``flocking.swarm_step`` (what a UAV process
runs), ``flock_kernel.swarm_step`` interpreted on Python lists, the simulator's driver
``flock_compiled.step_fleet`` compiled by numba over a whole batch (and interpreted), and
``batch_step.swarm_step_batch`` (the simulator's numpy fallback). On random states (the
strategies of ``test_batch_step``: obstacles, coincident neighbours, stalled ones, kept sides)
and on the states of real runs of every world (``test_kernel_along_every_world``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_batch_step import PARAMS, batch, bits, row_bits, scalar_bits

from swarmnet.config import load_scenario
from swarmnet.core import flock_kernel as fk
from swarmnet.core import neighbour_kernel as nk
from swarmnet.core.batch_step import NeighbourSlots, as_rows, swarm_step_batch
from swarmnet.core.flocking import swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.neighbour_rows import NeighbourRows
from swarmnet.core.params import ObstacleParams, SwarmParams
from swarmnet.core.types import Box, Cylinder, Vec3
from swarmnet.sim import compiled, flock_compiled, simulate
from swarmnet.sim.flock_compiled import (
    INTERPRETED_HITS,
    CompiledFlock,
    obstacle_table,
    step_fleet,
)

ROOT = Path(__file__).resolve().parents[2]
WORLDS = sorted(p.stem for p in (ROOT / "worlds").glob("*.toml"))
LIMITS = (2.0, 12.0)
COMPILED = flock_compiled.kernel()


def kernel_step(
    p: Vec3,
    v: Vec3,
    nbs: Sequence[Neighbour],
    field: ObstacleField | None,
    goal: Vec3 | None,
    limits: tuple[float, float],
    params: SwarmParams,
    sides: dict[int, int],
) -> tuple[bytes, dict[int, int]]:
    """The interpreted kernel on plain lists: its result's bytes and the sides it chose."""
    o = params.obstacle
    hits = []
    obs: list[float] = []
    if field is not None and len(field):
        hits = field.within(p, max(o.range_m, o.lookahead_m))
        obs = obstacle_table(field.arrays).tolist()
    ids, off, vel, stalled, h_index, h_dist, h_normal = fk.as_sequences(nbs, hits)
    chosen = [0] * len(hits)
    g = goal if goal is not None else (0.0, 0.0, 0.0)
    out = fk.swarm_step(
        p[0], p[1], p[2], v[0], v[1], v[2], 0, len(nbs), ids, off, vel, stalled,
        0, len(hits), h_index, h_dist, h_normal, obs,
        0, len(sides), list(sides), list(sides.values()), chosen,
        goal is not None, g[0], g[1], g[2], fk.constants(params, limits),
    )  # fmt: skip
    picked = {hits[m].index: chosen[m] for m in range(len(hits)) if chosen[m]}
    return bits(out), picked


def flock_step(
    step: Any,
    hits: flock_compiled.HitKernels | None,
    uavs: list[Any],
    field: ObstacleField | None,
    goal: Vec3 | None,
    limits: tuple[float, float] = LIMITS,
    params: SwarmParams = PARAMS,
) -> CompiledFlock:
    """``CompiledFlock`` over the batch ``uavs`` (kept sides as given), after one step."""
    flock = CompiledFlock(len(uavs), field, goal, limits, params, step, hits)
    kept = [(i, k, s) for i, u in enumerate(uavs) for k, s in sorted(u[3].items())]
    flock.kept_owner = np.array([q[0] for q in kept], np.int64)
    flock.kept_obstacle = np.array([q[1] for q in kept], np.int64)
    flock.kept_side = np.array([q[2] for q in kept], np.int64)
    rows = as_rows(NeighbourSlots.from_neighbours([u[2] for u in uavs]))
    position = np.array([u[0] for u in uavs], dtype=float).reshape(-1, 3)
    velocity = np.array([u[1] for u in uavs], dtype=float).reshape(-1, 3)
    flock.step(position, velocity, rows.owner, rows.ids, rows.offset, rows.velocity, rows.stalled)
    return flock


def flock_bits(flock: CompiledFlock, i: int) -> bytes:
    return bits(tuple(flock.last[i].tolist()))


def check_all(field, goal, uavs, params: SwarmParams = PARAMS) -> None:  # type: ignore[no-untyped-def]
    """Every execution of the batch ``uavs`` against the scalar step, UAV by UAV."""
    flocks = [flock_step(step_fleet, INTERPRETED_HITS, uavs, field, goal, params=params)]
    if COMPILED is not None:
        # The hits chosen by the compiled hit_kernel, and by steering_hits.
        for hits in (flock_compiled.hit_kernels(), None):
            flocks.append(flock_step(COMPILED, hits, uavs, field, goal, params=params))
    together = swarm_step_batch(
        np.array([u[0] for u in uavs], dtype=float).reshape(-1, 3),
        np.array([u[1] for u in uavs], dtype=float).reshape(-1, 3),
        NeighbourSlots.from_neighbours([u[2] for u in uavs]),
        field,
        goal,
        LIMITS,
        params,
        [u[3] for u in uavs],
    )
    for i, (p, v, nbs, sides) in enumerate(uavs):
        scalar = swarm_step(p, v, nbs, field, goal, LIMITS, params, sides)
        want = scalar_bits(scalar)
        got, picked = kernel_step(p, v, nbs, field, goal, LIMITS, params, sides)
        assert got == want, i
        assert picked == scalar.sides, i
        assert row_bits(together, i) == want, i
        for flock in flocks:
            assert flock_bits(flock, i) == got, i
            assert flock.sides(i) == scalar.sides, i


@settings(max_examples=200, deadline=None)
@given(batch())
def test_kernel_is_the_scalar_step_bit_for_bit(case) -> None:  # type: ignore[no-untyped-def]
    field, goal, uavs = case
    check_all(field, goal, uavs)


OBSTACLE_PARAMS = (
    ObstacleParams(),
    ObstacleParams(tangential_gain=0.0),  # no steer-around: repulsion only
    ObstacleParams(lookahead_m=2.0),  # the look-ahead shorter than the range
    ObstacleParams(range_m=6.0, follow_speed_m=0.0, tie_band_m=3.0),
)


@settings(max_examples=80, deadline=None)
@given(
    batch(),
    st.floats(0.5, 5.0),
    st.floats(1.0, 40.0),
    st.sampled_from(OBSTACLE_PARAMS),
    st.floats(0.0, 0.5),
)
def test_kernel_with_other_parameters(  # type: ignore[no-untyped-def]
    case, braking: float, rate: float, obstacle, response: float
) -> None:
    """A finite braking deceleration (the look-ahead terms and the clearance rule's braking
    share, with a lag), another loop rate and other obstacle parameters."""
    field, goal, uavs = case
    params = SwarmParams(
        braking_mps2=braking, loop_rate_hz=rate, obstacle=obstacle, response_s=response
    )
    check_all(field, goal, uavs, params)


def test_coincident_direction_compiled() -> None:
    """The coincident push's cos and sin (numba's libm calls) for many ids."""
    if COMPILED is None:
        pytest.skip("numba not installed or SWARMNET_JIT=0")
    twin = compiled.twins(flock_compiled.FAMILY)  # numba's (those built ahead export less)
    assert twin is not None
    for uav_id in [*range(0, 3000), 2**31 - 1, 10**9 + 7]:
        assert bits(twin["coincident_direction"](uav_id)) == bits(
            nk.coincident_direction(uav_id)
        ), uav_id


def test_a_difference_is_seen() -> None:
    """The comparison can fail: a neighbour one ulp away changes the bytes."""
    nb = Neighbour(1, (1.0, 0.5, 0.0), (0.1, 0.0, 0.0))
    other = Neighbour(1, (math.nextafter(1.0, 2.0), 0.5, 0.0), (0.1, 0.0, 0.0))
    got, _ = kernel_step(
        (0.0, 0.0, 5.0), (0.1, 0.0, 0.0), [nb], None, (20.0, 0.0, 5.0), LIMITS, PARAMS, {}
    )
    b = swarm_step(
        (0.0, 0.0, 5.0), (0.1, 0.0, 0.0), [other], None, (20.0, 0.0, 5.0), LIMITS, PARAMS
    )
    assert got != scalar_bits(b)


def _rows_as_neighbours(
    owner: np.ndarray,
    ids: np.ndarray,
    off: np.ndarray,
    vel: np.ndarray,
    stalled: np.ndarray,
    i: int,
) -> list[Neighbour]:
    at = np.flatnonzero(owner == i).tolist()
    return [
        Neighbour(int(ids[k]), tuple(off[k].tolist()), tuple(vel[k].tolist()), bool(stalled[k]))  # type: ignore[arg-type]
        for k in at
    ]


RUNS = [(w, None, 20.0, ()) for w in WORLDS] + [
    # Many neighbours, lost and delayed frames (stale, carried-forward rows).
    (
        "forest9_3d",
        30,
        8.0,
        (
            "groups.0.spread_m=9.13",
            "forest.clear_m=14.61",
            "radio.loss.iid_p=0.3",
            "radio.delay.base_s=0.05",
            "radio.delay.jitter=normal",
            "radio.delay.jitter_s=0.03",
        ),
    ),  # fmt: skip
]


@pytest.mark.parametrize(("world", "uavs", "duration", "overrides"), RUNS)
def test_kernel_along_every_world(
    world: str, uavs: int | None, duration: float, overrides: tuple[str, ...], monkeypatch: Any
) -> None:
    """Every loop of a real run: the simulator's step (compiled when numba is on, else the
    driver interpreted) against ``swarm_step`` UAV by UAV and ``swarm_step_batch``, on the
    very inputs the run gave it (neighbour rows, kept sides, FCL's obstacle hits)."""
    scenario = load_scenario(
        ROOT / "worlds" / f"{world}.toml", uavs=uavs, duration_s=duration, overrides=list(overrides)
    )
    field = ObstacleField(scenario.obstacles)
    goal = scenario.goal.position if scenario.goal else None
    params, limits = scenario.swarm, scenario.altitude
    checked = {"loops": 0, "sides": 0, "neighbours": 0}
    real_step = CompiledFlock.step

    def checked_step(self: CompiledFlock, position, velocity, owner, ids, off, vel, stalled):  # type: ignore[no-untyped-def]
        n = len(position)
        before = [self.sides(i) for i in range(n)]
        target, velocity_out = real_step(self, position, velocity, owner, ids, off, vel, stalled)
        after = [self.sides(i) for i in range(n)]
        rows = NeighbourRows(owner, ids, off, vel, stalled, n)
        together = swarm_step_batch(position, velocity, rows, field, goal, limits, params, before)
        for i in range(n):
            nbs = _rows_as_neighbours(owner, ids, off, vel, stalled, i)
            p = tuple(position[i].tolist())
            v = tuple(velocity[i].tolist())
            scalar = swarm_step(p, v, nbs, field, goal, limits, params, before[i])  # type: ignore[arg-type]
            want = scalar_bits(scalar)
            assert flock_bits(self, i) == want, (world, i)
            assert after[i] == scalar.sides, (world, i)
            assert row_bits(together, i) == want, (world, i)
            assert together.sides[i] == scalar.sides, (world, i)
            checked["sides"] += bool(scalar.sides)
            checked["neighbours"] += len(nbs)
        checked["loops"] += 1
        return target, velocity_out

    monkeypatch.setattr(CompiledFlock, "step", checked_step)
    step = COMPILED if COMPILED is not None else step_fleet
    hits = flock_compiled.hit_kernels() or INTERPRETED_HITS

    def make(n, field_, goal_, limits_, params_):  # type: ignore[no-untyped-def]
        return CompiledFlock(n, field_, goal_, limits_, params_, step, hits)

    monkeypatch.setattr(flock_compiled, "make", make)
    simulate(scenario)
    assert checked["loops"] == scenario.loops
    assert checked["neighbours"] > 0
    if world.startswith(("forest", "cylinder", "wall")):  # they steer round within 20 s
        assert checked["sides"] > 0, world


def test_the_compiled_code_has_no_fused_multiply_add() -> None:
    """Compiled afresh (cached code cannot be inspected): a contraction a * b + c -> fma
    rounds once instead of twice and would break the bits. The CPU here has FMA."""
    if COMPILED is None:
        pytest.skip("numba not installed or SWARMNET_JIT=0")
    fresh = compiled.twins(flock_compiled.FAMILY, cache=False)
    assert fresh is not None
    field = ObstacleField((Cylinder(3.0, 0.0, 0.5), Box((0.0, 6.0, 5.0), (8.0, 1.0, 10.0))))
    nbs = [
        Neighbour(2, (1.0, 0.5, 0.0), (0.1, 0.0, 0.0)),
        Neighbour(5, (0.0, 0.0, 0.0), (0.0,) * 3),
    ]
    uavs = [
        ((0.0, 0.0, 5.0), (0.1, 0.05, 0.0), nbs, {}),
        ((1.0, 0.5, 5.0), (0.1, 0.0, 0.0), [], {}),
    ]
    kernels = (fresh["select_pairs"], fresh["rank_hits"])
    flock = flock_step(fresh["step_fleet"], kernels, uavs, field, (20.0, 0.0, 5.0))
    assert flock_bits(flock, 0) == scalar_bits(
        swarm_step(*uavs[0][:3], field, (20.0, 0.0, 5.0), LIMITS, PARAMS)  # type: ignore[misc]
    )
    assembly = "\n".join(text for f in fresh.values() for text in f.inspect_asm().values())  # type: ignore[attr-defined]
    assert "sqrtsd" in assembly  # the asm is the kernel's
    assert "fmadd" not in assembly and "fmsub" not in assembly and "fnmadd" not in assembly


@pytest.mark.parametrize("world", ["forest9_3d", "wall_3d_6"])
def test_without_numba_the_simulator_keeps_the_batch_step(
    world: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``SWARMNET_JIT=0``: no kernel, ``swarm_step_batch`` flies, the same trajectory."""
    scenario = load_scenario(ROOT / "worlds" / f"{world}.toml", duration_s=15.0)
    fast = simulate(scenario).metrics["trajectory_sha256"]
    monkeypatch.setenv("SWARMNET_JIT", "0")
    assert flock_compiled.kernel() is None
    assert flock_compiled.make(1, None, None, LIMITS, PARAMS) is None
    assert simulate(scenario).metrics["trajectory_sha256"] == fast
