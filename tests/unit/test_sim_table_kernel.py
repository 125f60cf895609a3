"""The compiled hear of the neighbour tables keeps the table the numpy passes keep."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from swarmnet.core.params import CohesionParams, SwarmParams
from swarmnet.sim import compiled, table_kernel
from swarmnet.sim.tables import NeighbourTables

N = 40
COLUMNS = ("key", "stamp", "seq", "position", "velocity", "goal_distance", "received", "order")


def rounds(seed: int, count: int) -> list[tuple[float, tuple[np.ndarray, ...]]]:
    """Rounds of deliveries (each pair once, ascending key): known and new pairs, current,
    late, stale and future stamps, newer, older and jumping sequence numbers."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        now = 0.1 * k
        keys = np.unique(rng.choice(N * N, rng.integers(1, 500), replace=False))
        receiver, sender = np.divmod(keys, N)
        e = len(keys)
        stamp = now - rng.choice([0.0, 0.0, 0.0, 0.3, 1.5, -0.5], e)
        seq = k + rng.choice([0, 0, 0, -1, -5, 12], e)
        pos, vel = rng.normal(0.0, 10.0, (e, 3)), rng.normal(0.0, 1.0, (e, 3))
        goal = rng.uniform(0.0, 50.0, e)
        out.append((now, (receiver, sender, stamp, seq.astype(np.int64), pos, vel, goal)))
    return out


def fly(hear: Callable[..., Any] | None, seed: int, then_prune: bool = False) -> list[Any]:
    """Every round's outcome and the tables afterwards, with ``hear`` as the kernel (None:
    the numpy passes), pruning in its pass with ``then_prune``."""
    tables = NeighbourTables(N, SwarmParams(), None)
    seen: list[Any] = []
    for now, delivery in rounds(seed, 40):
        if hear is None:
            tables._kernels = lambda more: None  # type: ignore[method-assign]
        else:
            tables._kernels = lambda more: {"hear_merge": hear}  # type: ignore[method-assign]
        accepted, joined = tables.hear(*delivery, now, then_prune=then_prune)
        tables.end_hearing(len(delivery[0]))
        lost = tables.prune(now)
        seen.append((accepted, joined, lost.receiver, lost.sender, dict(tables.rejected)))
        seen.append([getattr(tables, c).copy() for c in COLUMNS])
    return seen


def assert_same(a: list[Any], b: list[Any]) -> None:
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            if isinstance(u, dict):
                assert u == v
            else:
                np.testing.assert_array_equal(u, v)
                assert u.dtype == v.dtype


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_interpreted_kernel_keeps_the_numpy_table(seed: int) -> None:
    numpy_path = fly(None, seed)
    assert_same(fly(table_kernel.hear_merge, seed), numpy_path)
    assert_same(fly(table_kernel.hear_merge, seed, then_prune=True), numpy_path)
    outcomes = [x for x in numpy_path[0::2]]
    assert sum(int(o[0].sum()) for o in outcomes) > 0  # taken in
    assert sum(int((~o[0]).sum()) for o in outcomes) > 0  # refused or older
    assert all(outcomes[-1][4][r] > 0 for r in ("stale", "future", "seq_jump"))
    assert sum(len(o[2]) for o in outcomes) > 0  # some entries timed out


@pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0")
def test_the_compiled_kernel_keeps_the_numpy_table() -> None:
    kernels = table_kernel.kernels()
    assert kernels is not None
    assert_same(fly(kernels["hear_merge"], 4), fly(None, 4))
    assert_same(fly(kernels["hear_merge"], 4, then_prune=True), fly(None, 4))


@pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0")
def test_a_run_is_the_same_with_the_compiled_hear(monkeypatch: pytest.MonkeyPatch) -> None:
    from pathlib import Path

    from swarmnet.config import load_scenario
    from swarmnet.sim import simulate

    path = Path(__file__).resolve().parents[2] / "worlds" / "forest9_3d.toml"
    more = ["groups.0.spread_m=12", "forest.clear_m=20", "radio.loss.iid_p=0.3"]
    scenario = load_scenario(path, uavs=60, duration_s=6.0, overrides=more)
    with monkeypatch.context() as off:
        off.setenv("SWARMNET_JIT", "0")  # every compiled path off: the numpy passes
        numpy_path = simulate(scenario)
    monkeypatch.setattr(table_kernel, "KERNEL_MIN_ENTRIES", 0)
    kernel_path = simulate(scenario)
    assert kernel_path.metrics == numpy_path.metrics
    assert kernel_path.events == numpy_path.events


def localize(kernel: Callable[..., Any] | None, seed: int) -> list[Any]:
    """Every round's ``neighbours`` (entries, offsets, velocities, stalled) of tables with a
    goal, with ``kernel`` as the compiled pass (None: the numpy passes)."""
    params = SwarmParams(cohesion=CohesionParams(patience_s=1.0))
    tables = NeighbourTables(N, params, (40.0, 0.0, 5.0))
    tables._kernels = lambda more: None  # type: ignore[method-assign]
    rng = np.random.default_rng(seed + 100)
    seen: list[Any] = []
    for now, delivery in rounds(seed, 40):
        tables.hear(*delivery, now)
        tables.end_hearing(len(delivery[0]))
        tables.prune(now)
        own = rng.normal(0.0, 10.0, (N, 3))
        mine = rng.uniform(0.0, 50.0, N)
        stamp = now + rng.choice([0.0, 0.1])  # some entries carried forward by their age
        if kernel is None:
            entries, offset, velocity, stalled = tables.neighbours(own, mine, stamp, now)
        else:
            tables.compiled = True
            table_kernel.kernels = lambda: {"neighbours_pass": kernel}  # type: ignore[assignment]
            entries, offset, velocity, stalled = tables.neighbours(own, mine, stamp, now)
        seen.append((entries.receiver, entries.sender, offset, velocity, stalled))
    return seen


def test_the_neighbours_pass_localizes_as_the_numpy_passes(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    numpy_path = localize(None, 5)
    made = table_kernel.kernels()
    kernel_paths = [table_kernel.neighbours_pass]
    if made is not None:
        kernel_paths.append(made["neighbours_pass"])
    for kernel in kernel_paths:
        with monkeypatch.context() as patch:
            patch.setattr(table_kernel, "kernels", table_kernel.kernels)  # restored after
            assert_same(localize(kernel, 5), numpy_path)
    stalled = np.concatenate([s[4] for s in numpy_path])
    assert 0 < int(stalled.sum()) < len(stalled)  # some stalled, some not: the test can fail
