"""The fault matrix of the README: one realtime ``nav_3d_5`` run (30 s) per fault, measured.

    python benchmarks/bench_fault_matrix.py [--out DIR] [--duration S]

Prints the README's table: fault | survived | collisions | goal reached | recording lost |
exit code. "Recording lost" is the largest number of seconds of samples any UAV that was not
lost is missing from the run folder's recording (all segments). The launcher-SIGKILL row has
no verdict (the launcher is gone); it says how long its children outlived it.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from swarmnet.segments import read_run_folder  # noqa: E402

T = 10.0
ROWS: list[tuple[str, list[str]]] = [
    ("none", []),
    ("kill 1 UAV", [f'faults=[{{t_s={T}, action="kill", target="uav2"}}]']),
    ("kill a third (2 of 5)", [f'faults=[{{t_s={T}, action="kill", target="uav1"}},'
                               f' {{t_s={T}, action="kill", target="uav3"}}]']),
    ("SIGSTOP a UAV 5 s", [f'faults=[{{t_s={T}, action="stop", target="uav2", duration_s=5.0}}]']),
    ("radio kill (restarted)", [f'faults=[{{t_s={T}, action="kill", target="radio"}}]']),
    ("radio SIGSTOP 3 s", [f'faults=[{{t_s={T}, action="stop", target="radio", duration_s=3.0}}]']),
    ("router kill (restarted)", [f'faults=[{{t_s={T}, action="kill", target="router"}}]']),
    ("router kill, no restart", [f'faults=[{{t_s={T}, action="kill", target="router"}}]',
                                 "supervision.max_restarts=0"]),
    ("recorder kill (restarted)", [f'faults=[{{t_s={T}, action="kill", target="recorder"}}]']),
    ("cpu_hog both cores 10 s", [f'faults=[{{t_s={T}, action="cpu_hog", target="host",'
                                 f' duration_s=10.0}}]']),
    ("partition 10 s, heal", [f'radio_schedule=[{{t_s={T}, action="partition",'
                              f' groups=[[0, 1], [2, 3, 4]]}}, {{t_s={T + 10}, action="heal"}}]']),
]  # fmt: skip


def _descendants(pid: int) -> list[int]:
    out, stack = [], [pid]
    while stack:
        for task in Path(f"/proc/{stack.pop()}/task").glob("*"):
            try:
                kids = [int(c) for c in (task / "children").read_text().split()]
            except OSError:
                continue
            out += kids
            stack += kids
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _run(out: Path, duration: float, sets: list[str]) -> int:
    args = [sys.executable, "-m", "cli", "run", "nav_3d_5", "--headless",
            "--duration", f"{duration:g}", "--out", str(out)]  # fmt: skip
    for s in sets:
        args += ["--set", s]
    with (out.parent / f"{out.name}.err").open("wb") as err:
        return subprocess.run(args, cwd=ROOT, stderr=err, stdout=subprocess.DEVNULL,
                              timeout=240, start_new_session=True).returncode  # fmt: skip


def _row(name: str, out: Path, code: int) -> str:
    metrics = json.loads((out / "metrics.json").read_text())
    runtime = json.loads((out / "runtime.json").read_text())
    lost = set(runtime["lost"])
    n = metrics["uavs"]
    data = read_run_folder(out)
    loops = metrics["loops"]
    present = {int(k): i for i, k in enumerate(data.loops)}
    worst = 0
    for col, uid in enumerate(data.uav_ids):
        if uid in lost:
            continue
        have = sum(
            1
            for k in range(loops)
            if k in present and not np.isnan(data.positions[present[k], col, 0])
        )
        worst = max(worst, loops - have)
    goal = metrics["goal"]
    reached = f"{goal['reached']}/{n - len(lost)}" if goal else "-"
    outcomes = ", ".join(f["outcome"] for f in metrics.get("faults", [])) or "-"
    return (
        f"| {name} | {n - len(lost)}/{n} ({outcomes}) | {metrics['collisions']} | {reached} | "
        f"{worst * 0.1:.1f} s | {code} |"
    )


def _launcher_kill(out: Path, duration: float) -> str:
    args = [sys.executable, "-m", "cli", "run", "nav_3d_5", "--headless",
            "--duration", f"{duration:g}", "--out", str(out)]  # fmt: skip
    p = subprocess.Popen(args, cwd=ROOT, stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                         start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while not (out / "run.mcap").exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(T)
        tree = _descendants(p.pid)
        os.kill(p.pid, signal.SIGKILL)
        t0 = time.monotonic()
        while any(_alive(c) for c in tree) and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        gone = time.monotonic() - t0
    finally:
        p.wait(timeout=10)
    return (
        f"| launcher SIGKILL | - (every child of {len(tree)} gone {gone:.2f} s later) | - | - | "
        f"- | -9 (launcher) |"
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="keep the run folders here")
    parser.add_argument("--duration", type=float, default=30.0)
    args = parser.parse_args()
    base = args.out or Path(tempfile.mkdtemp(prefix="fault-matrix-"))
    base.mkdir(parents=True, exist_ok=True)
    try:
        print("| fault | survived (outcome) | collisions | goal reached | recording lost | exit |")
        print("|---|---|---|---|---|---|")
        for i, (name, sets) in enumerate(ROWS):
            out = base / f"row{i}"
            code = _run(out, args.duration, sets)
            print(_row(name, out, code), flush=True)
        print(_launcher_kill(base / "launcher", args.duration), flush=True)
    finally:
        if args.out is None:  # only --out keeps the run folders
            shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
