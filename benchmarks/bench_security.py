"""What security costs a realtime run: credentials + router access control vs ``--insecure``.

Runs ``swarm run nav_3d_5 --uavs N --clock realtime --headless`` (``bench_runtime.bench``)
alternately with security (the default) and with ``--insecure``, ``--repeat`` times each, and
prints a markdown table of the mean and the range (min-max) over the repeats of: CPU while
flying (cores, every process of the run), loop overrun ratio, odometry age p50/p99. Alternating
spreads the load of a shared machine over both sides; report the spread with the figures.

Usage: ``.venv/bin/python benchmarks/bench_security.py [--uavs 30] [--duration 20]
[--repeat 3]``. Linux only.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_runtime import bench  # noqa: E402

KEYS = ("flight_cores", "overrun", "age_p50", "age_p99")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uavs", type=int, default=30)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    runs: dict[str, list[dict[str, float | None]]] = {"secure": [], "insecure": []}
    for i in range(args.repeat):
        for mode in runs:
            extra = ("--insecure",) if mode == "insecure" else ()
            with tempfile.TemporaryDirectory(prefix=f"bench_security_{mode}_") as tmp:
                r = bench(args.uavs, args.duration, "kinematic", Path(tmp) / "run", extra)
            runs[mode].append(r)
            print(f"{mode} #{i + 1}: " + ", ".join(f"{k} {r[k]}" for k in KEYS),
                  file=sys.stderr, flush=True)  # fmt: skip
    print(
        f"\n`swarm run nav_3d_5 --uavs {args.uavs} --clock realtime`, {args.duration:g} s, "
        f"{args.repeat} runs each (alternating), {os.cpu_count()} cores; mean (min-max)\n"
    )
    print(
        "| security | CPU flying (cores) | loop overrun | odom age p50 (ms) | odom age p99 (ms) |"
    )
    print("|---|---:|---:|---:|---:|")
    for mode, rows in runs.items():
        cells = []
        for key, scale, fmt in (("flight_cores", 1, ".2f"), ("overrun", 100, ".2f"),
                                ("age_p50", 1, ".1f"), ("age_p99", 1, ".1f")):  # fmt: skip
            values = [scale * float(r[key] or 0.0) for r in rows]
            cells.append(
                f"{statistics.mean(values):{fmt}} ({min(values):{fmt}}-{max(values):{fmt}})"
            )
        cells[1] += " %"
        name = "on (usrpwd + access control)" if mode == "secure" else "off (`--insecure`)"
        print(f"| {name} | " + " | ".join(cells) + " |")
    cpu = {
        m: statistics.mean(float(r["flight_cores"] or 0) for r in rows) for m, rows in runs.items()
    }
    print(f"\nCPU with security / without: {cpu['secure'] / cpu['insecure']:.3f}")


if __name__ == "__main__":
    main()
