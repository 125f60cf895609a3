"""``swarm sim`` as a user runs it, whole processes of two (or more) trees alternated.

    flock /work/bench.lock .venv/bin/python benchmarks/bench_cli_ab.py --trees OTHER . \
        [--rows mr9 9 100 9start mr9start] [--repeat 5]

Each process is what the installed ``swarm`` script runs (a script named ``swarm`` calling
``cli.main:main``, so it ends as the user's does, ``cli.main.end_process``), with the tree's
root first on ``sys.path`` (a detached checkout of another commit runs with this virtualenv;
the kernels built ahead of time are shared when their sources agree). Per repeat and row the
trees take turns, in A B then B A order, so both meet the same minutes of the host. Wall time
is taken from the start to the child's exit as ``os.wait4`` returns it (a blocking wait:
``Popen.wait(timeout=...)`` polls every 50 ms and rounds every figure up to its grid), CPU
time (user + system) from its resource usage, and the host's speed just before each process
(``host_speed``). The ``start`` rows are 0.1 s of flight: the start-up and the end alone.

It also says whether every tree wrote the same ``metrics.json`` and ``run.mcap``.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from bench_sim import ROWS
from host_speed import HOST_NOTE, HostSpeed

ROOT = Path(__file__).resolve().parents[1]

_START = ["sim", "forest9_3d", "--quiet", "--out", "OUT", "--duration", "0.1"]
START_ROWS = {"9start": _START, "mr9start": [*_START, "--fidelity", "multirotor"]}
"""Start-up rows: one loop of flight, so the process is its start and its end."""

SCRIPT = """\
import sys
sys.path.insert(0, {root!r})
from cli.main import main
if __name__ == "__main__":
    sys.exit(main())
"""
"""pip's ``swarm`` script, with the tree's root first on the path."""


def command(key: str) -> tuple[list[str], float]:
    """The row's ``swarm`` arguments (without ``--out``) and its simulated seconds."""
    if key in START_ROWS:
        return START_ROWS[key], 0.1
    row = ROWS[key]
    return row.cli(Path("OUT"))[3:], row.scenario().duration_s


def run(script: Path, args: list[str], timeout_s: float = 600.0) -> tuple[float, float, str]:
    """(wall s, CPU s, digest of metrics.json + run.mcap) of one ``swarm`` process."""
    with tempfile.TemporaryDirectory() as out:
        argv = [a if a != "OUT" else out for a in args]
        started = time.perf_counter()
        proc = subprocess.Popen([sys.executable, str(script), *argv], start_new_session=True)
        timer = threading.Timer(timeout_s, proc.kill)  # the wait's bound
        timer.start()
        try:
            _pid, status, usage = os.wait4(proc.pid, 0)
            wall = time.perf_counter() - started
            proc.returncode = os.waitstatus_to_exitcode(status)
        finally:
            timer.cancel()
            if proc.returncode is None:
                proc.kill()
                proc.wait(timeout=10)
        if proc.returncode not in (0, 1):  # 1: a collision, still a run
            raise SystemExit(f"{script} {' '.join(argv)} exited {proc.returncode}")
        digest = hashlib.sha256()
        for name in ("metrics.json", "run.mcap"):
            digest.update((Path(out) / name).read_bytes())
    return wall, usage.ru_utime + usage.ru_stime, digest.hexdigest()[:12]


def paired(first: list[tuple[float, float, str]], other: list[tuple[float, float, str]]) -> str:
    """Repeat by repeat (the same minutes), ``other`` less ``first``: the median difference in
    ms and how many of the pairs were lower, wall and CPU."""
    if first is other:
        return "-"
    cells = []
    for i in (0, 1):
        deltas = [(b[i] - a[i]) * 1e3 for a, b in zip(first, other, strict=True)]
        lower = sum(d < 0 for d in deltas)
        cells.append(f"{statistics.median(deltas):+.0f} ms ({lower} of {len(deltas)} lower)")
    return ", ".join(cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", nargs="+", type=Path, default=[ROOT])
    parser.add_argument("--rows", nargs="+", default=["mr9", "9", "100", "9start", "mr9start"])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    trees = [t.resolve() for t in args.trees]
    for tree in trees:  # the bytecode brought up to date, as scripts/_venv.sh leaves it
        subprocess.run(
            [sys.executable, "-m", "compileall", "-q", "swarmnet", "cli"],
            cwd=tree, check=True, stdout=subprocess.DEVNULL, timeout=300,
        )  # fmt: skip
    samples: dict[tuple[str, Path], list[tuple[float, float, str]]] = {}
    hosts: dict[tuple[str, Path], HostSpeed] = {}
    when = time.strftime("%H:%M", time.gmtime())
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as bin_dir:
        scripts = {}
        for i, tree in enumerate(trees):
            script = Path(bin_dir) / str(i) / "swarm"
            script.parent.mkdir()
            script.write_text(SCRIPT.format(root=str(tree)), encoding="utf-8")
            scripts[tree] = script
        for repeat in range(args.repeat):
            for key in args.rows:
                argv, _ = command(key)
                for tree in trees if repeat % 2 == 0 else trees[::-1]:
                    host = hosts.setdefault((key, tree), HostSpeed())
                    host.before_run()
                    samples.setdefault((key, tree), []).append(run(scripts[tree], argv))
    print(f"{when}-{time.strftime('%H:%M', time.gmtime())} UTC, load average {load:.1f} -> "
          f"{os.getloadavg()[0]:.1f} (2 shared cores), {args.repeat} processes a row and "
          "tree, alternated\n")  # fmt: skip
    print(HOST_NOTE.format(what="process") + "\n")
    print("| row | tree | wall s min-max | wall s median | sim s / wall s | CPU s median "
          "| host µs | pairs: wall, CPU against the first tree | outputs |")  # fmt: skip
    print("|---|---|---:|---:|---:|---:|---:|---|---|")
    for key in args.rows:
        _, sim_s = command(key)
        digests = {d for tree in trees for _w, _c, d in samples[(key, tree)]}
        same = "the same" if len(digests) == 1 else f"{len(digests)} different"
        for tree in trees:
            rows = samples[(key, tree)]
            walls = sorted(w for w, _c, _d in rows)
            wall = statistics.median(walls)
            cpu = statistics.median(c for _w, c, _d in rows)
            print(f"| {key} | {tree.name} | {walls[0]:.3f}-{walls[-1]:.3f} | {wall:.3f} | "
                  f"{sim_s / wall:.1f}x | {cpu:.3f} | {hosts[(key, tree)].cell()} | "
                  f"{paired(samples[(key, trees[0])], rows)} | {same} |")  # fmt: skip


if __name__ == "__main__":
    main()
