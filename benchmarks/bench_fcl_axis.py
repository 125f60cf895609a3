"""What one obstacle query costs inside a tree, by the distance to its axis: FCL alone and
``ObstacleField.query_fcl`` (the closed form in ``near_axis``'s zone, FCL elsewhere).

Plain script: ``.venv/bin/python benchmarks/bench_fcl_axis.py [--repeat R]``. A tree of radius
1 m, 30 m tall, at the origin; the point 15 m up (the side nearest), at 0.5 to 0 radii from the
axis, and on the axis with a cap nearer than the side by 1e-2 to 1e-6 m. Each row: the CPU
time of one query, the best of R, and the distance FCL and ``query_fcl`` give. The rows below
1e-4 take FCL about a second each. Ends with the cProfile table of FCL's query on the axis
(``fcl.distance`` is compiled: its time, all of it FCL's EPA, shows as ``query_fcl``'s own).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time

from swarmnet.core.geometry import AXIS_ZONE_REL, ObstacleField, axis_zone, near_axis
from swarmnet.core.types import Cylinder, Vec3

TREE = Cylinder(0.0, 0.0, 1.0, 0.0, 30.0)


def cpu_ms(call: object, p: Vec3, repeat: int) -> tuple[float, float]:
    """Best CPU ms of ``call(0, p)`` over ``repeat`` calls, and its distance."""
    best, distance = float("inf"), float("nan")
    for _ in range(repeat):
        start = time.process_time()
        hit = call(0, p)  # type: ignore[operator]
        best = min(best, time.process_time() - start)
        distance = hit.distance
    return best * 1e3, distance


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="calls per row, best kept (3)")
    args = parser.parse_args()
    field = ObstacleField((TREE,))
    zone = axis_zone(TREE)
    assert zone is not None
    # FCL alone: the field with its zone emptied (width 0), so every query goes to FCL.
    fcl_only = ObstacleField((TREE,))
    fcl_only._axis_zones = [(*zone[:5], 0.0)]
    rows: list[tuple[str, Vec3]] = [
        (f"{rel:g} radii from the axis", (rel, 0.0, 15.0))
        for rel in (0.5, 0.1, 0.03, 0.01, 3e-3, 1e-3, 1e-4, 1e-5, 1e-6, 0.0)
    ]
    rows += [
        (f"on the axis, cap nearer by {m:g} m", (0.0, 0.0, 29.0 + m)) for m in (1e-2, 1e-4, 1e-6)
    ]
    print(f"zone: {AXIS_ZONE_REL:g} radii; CPU ms of one query, best of {args.repeat}\n")
    print("| point | in zone | FCL ms | query_fcl ms | FCL distance | query_fcl distance |")
    print("|---|:-:|---:|---:|---:|---:|")
    for label, p in rows:
        repeat = args.repeat if abs(p[0]) >= 1e-4 else 1  # the others take ~1 s
        fcl_ms, fcl_d = cpu_ms(fcl_only.query_fcl, p, repeat)
        mine_ms, mine_d = cpu_ms(field.query_fcl, p, args.repeat)
        inside = "yes" if near_axis(zone, p) else "no"
        print(
            f"| {label} | {inside} | {fcl_ms:.3f} | {mine_ms:.3f} | {fcl_d:.12f} | {mine_d:.12f} |"
        )
    profiler = cProfile.Profile()
    profiler.enable()
    fcl_only.query_fcl(0, (0.0, 0.0, 1.9))
    profiler.disable()
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(8)
    print("\ncProfile of FCL's query at (0, 0, 1.9), by own time:\n")
    print(text.getvalue())


if __name__ == "__main__":
    main()
