"""What one batched Algorithm-1 step costs: µs per call at N = 9, 100, 1000, by phase.

    flock /work/bench.lock .venv/bin/python benchmarks/bench_batch_step.py [--sizes 9 100 1000]

Two kinds of input. ``forest9_3d``: the real inputs of every loop of a scalar ``swarm sim``
of the world (9 UAVs, 60 s, recorded from its ``swarm_step`` calls). ``lattice N``: a
synthetic snapshot for any N: UAVs 3.5 m apart (the flock's spacing) with 0.5 m jitter, all
heading for a goal 60 m ahead, each hearing every UAV within 8 m (in id order), inside a
forest as dense as forest9_3d's (one tree of radius 0.3-0.6 m per 71 m²).

Each over an FCL field (the default) and a ``closed_form`` one. For each, the time of
``swarm_step_batch`` per call (best of ``--repeat`` passes over the
inputs, per-call mean of CPU time within a pass: the machine may be shared) against the scalar
``swarm_step`` for each UAV, and a profile table: the obstacle hits (``within_batch``), the
obstacle force, and the rest (neighbour forces, navigation, limits).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import swarmnet.core.agent as agent_module
from swarmnet.config import load_scenario
from swarmnet.core.batch_step import NeighbourSlots, swarm_step_batch
from swarmnet.core.flocking import swarm_step
from swarmnet.core.geometry import ObstacleField
from swarmnet.core.neighbour_forces import Neighbour
from swarmnet.core.obstacle_hits import within_batch
from swarmnet.core.params import SwarmParams
from swarmnet.core.types import Cylinder
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[1] / "worlds"
Case = tuple[Any, ...]
"""(positions, velocities, slots, field, goal, limits, params, sides, scalar calls)."""


def forest9_cases(duration: float) -> list[Case]:
    """The inputs of every loop of a scalar run of forest9_3d."""
    scenario = load_scenario(WORLDS / "forest9_3d.toml", duration_s=duration)
    calls: list[tuple[Any, ...]] = []
    loops: list[list[tuple[Any, ...]]] = []

    def recorded(*args: Any) -> Any:
        calls.append(args)
        return swarm_step(*args)

    agent_module.swarm_step = recorded  # type: ignore[assignment]
    try:
        simulate(
            scenario,
            progress=lambda _d, _t: (loops.append(list(calls)), calls.clear()),
            engine="reference",
        )
    finally:
        agent_module.swarm_step = swarm_step
    return [_case(c) for c in loops]


def _case(calls: list[tuple[Any, ...]]) -> Case:
    a = calls[0]
    return (
        np.array([c[0] for c in calls], dtype=float),
        np.array([c[1] for c in calls], dtype=float),
        NeighbourSlots.from_neighbours([c[2] for c in calls]),
        a[3],
        a[4],
        a[5],
        a[6],
        [dict(c[7]) for c in calls],
        calls,
    )


def lattice_case(n: int, seed: int = 1) -> Case:
    """A synthetic snapshot of N UAVs flying through a forest (see the module docstring)."""
    rng = np.random.default_rng(seed)
    side = math.ceil(math.sqrt(n))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    xy = grid * 3.5 + rng.normal(0.0, 0.5, (n, 2))
    pos = np.column_stack((xy, 5.0 + rng.normal(0.0, 0.3, n)))
    vel = np.column_stack((np.full(n, 0.18), rng.normal(0.0, 0.02, (n, 2))))
    lo, hi = xy.min(axis=0) - 10.0, xy.max(axis=0) + 10.0
    trees = int((hi - lo).prod() / 71.0)
    centres = lo + rng.random((trees, 2)) * (hi - lo)
    radii = rng.uniform(0.3, 0.6, trees)
    # Keep UAVs out of the trees (at least 1.2 m from a trunk).
    d = np.linalg.norm(xy[:, None, :] - centres[None], axis=-1) - radii
    keep = (d > 1.2).all(axis=0)
    field = ObstacleField(
        tuple(
            Cylinder(float(c[0]), float(c[1]), float(r))
            for c, r in zip(centres[keep], radii[keep], strict=True)
        )
    )
    goal = (float(hi[0] + 50.0), float(xy[:, 1].mean()), 5.0)
    tables = []
    for i in range(n):
        off = pos - pos[i]
        near = np.flatnonzero((np.einsum("ij,ij->i", off, off) < 64.0) & (np.arange(n) != i))
        tables.append(
            [Neighbour(int(k), tuple(off[k].tolist()), tuple(vel[k].tolist())) for k in near]
        )  # type: ignore[arg-type]
    calls = [
        (
            tuple(pos[i].tolist()),
            tuple(vel[i].tolist()),
            tables[i],
            field,
            goal,
            (2.0, 10.0),
            SwarmParams(),
            {},
        )
        for i in range(n)
    ]
    return _case(calls)


def best_us(fn: Callable[[Case], object], cases: list[Case], repeat: int) -> float:
    """Best over ``repeat`` passes of the mean µs per call of ``fn`` over ``cases``."""
    best = math.inf
    for _ in range(repeat):
        start = time.process_time()
        for c in cases:
            fn(c)
        best = min(best, (time.process_time() - start) / len(cases) * 1e6)
    return best


def batch(c: Case) -> object:
    return swarm_step_batch(*c[:8])


def scalar(c: Case) -> object:
    return [swarm_step(*a) for a in c[8]]


def hits_only(c: Case) -> object:
    o = c[6].obstacle
    return within_batch(c[3], c[0], max(o.range_m, o.lookahead_m))


def without_obstacles(c: Case) -> object:
    return swarm_step_batch(c[0], c[1], c[2], None, c[4], c[5], c[6], c[7])


def closed_form(cases: list[Case]) -> list[Case]:
    """The same inputs over a ``closed_form`` copy of their field (scalar and batch alike)."""
    fields: dict[int, ObstacleField] = {}
    out = []
    for c in cases:
        f = c[3]
        g = fields.setdefault(id(f), ObstacleField(f.obstacles, closed_form=True))
        calls = [(*a[:3], g, *a[4:]) for a in c[8]]
        out.append((*c[:3], g, *c[4:8], calls))
    return out


def row(name: str, cases: list[Case], repeat: int) -> None:
    n = cases[0][0].shape[0]
    k = cases[0][2].ids.shape[0]
    b = best_us(batch, cases, repeat)
    s = best_us(scalar, cases, repeat)
    h = best_us(hits_only, cases, repeat)
    free = best_us(without_obstacles, cases, repeat)
    force = max(b - free - h, 0.0)
    print(
        f"| {name} | {n} | {k} | {b:.0f} | {b / n:.1f} | {s:.0f} | {s / b:.1f}× "
        f"| {free:.0f} | {h:.0f} | {force:.0f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[9, 100, 1000])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--duration", type=float, default=60.0, help="forest9_3d seconds")
    args = parser.parse_args()
    print("µs per step of all N UAVs (best of passes); scalar = swarm_step per UAV\n")
    print(
        "| input | N | K slots | batch µs | µs per UAV | scalar µs | speed-up "
        "| neighbours+nav µs | hits µs | obstacle force µs |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    forest = forest9_cases(args.duration)
    row("forest9_3d, FCL", forest, args.repeat)
    row("forest9_3d, closed form", closed_form(forest), args.repeat)
    for n in args.sizes:
        cases = [lattice_case(n, seed) for seed in range(1, 4 if n >= 1000 else 11)]
        repeat = max(2, args.repeat // (2 if n >= 1000 else 1))
        row(f"lattice {n}, FCL", cases, repeat)
        row(f"lattice {n}, closed form", closed_form(cases), repeat)


if __name__ == "__main__":
    main()
