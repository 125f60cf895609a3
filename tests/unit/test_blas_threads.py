"""``swarm sim`` and the processes of ``swarm run`` load numpy with one OpenBLAS thread (its
pool was ~50 ms of each one's start-up)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from probes import probe

# The process's threads (OpenBLAS's are native: only /proc sees them) after a `swarm sim`.
_PROBE = """
import json, os, sys
import cli.main
code = cli.main.main(sys.argv[1:])
print(json.dumps({"code": code, "threads": len(os.listdir("/proc/self/task")),
                  "left": os.environ.get("OPENBLAS_NUM_THREADS"), "numpy": "numpy" in sys.modules}))
"""


def _sim(tmp_path: Path, env: dict[str, str | None]) -> dict[str, object]:
    args = ["sim", "forest9_3d", "--duration", "1", "--quiet", "--out", str(tmp_path / "run")]
    return json.loads(probe(_PROBE, *args, env=env, timeout=120).strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_swarm_sim_runs_on_one_blas_thread_and_leaves_the_environment_as_it_was(
    tmp_path: Path,
) -> None:
    unset = {"OPENBLAS_NUM_THREADS": None, "GOTO_NUM_THREADS": None, "OMP_NUM_THREADS": None}
    report = _sim(tmp_path, unset)
    assert report == {"code": 0, "threads": 1, "left": None, "numpy": True}


def test_a_thread_count_the_user_set_is_kept(tmp_path: Path) -> None:
    report = _sim(tmp_path, {"OPENBLAS_NUM_THREADS": "2"})
    assert report == {"code": 0, "threads": 2, "left": "2", "numpy": True}


# Each process command stopped by a bad --set once it has loaded what it runs (numpy with it)
# and before it connects: the threads then are OpenBLAS's alone.
_CLIENT = ["--connect", "tcp/127.0.0.1:7447", "--run", "r", "--insecure"]


@pytest.mark.parametrize(
    "command",
    [
        ["uav", "--id", "0", *_CLIENT],
        ["radio", *_CLIENT],
        ["clock", *_CLIENT],
        ["record", *_CLIENT],
        ["run", "--insecure"],
    ],
    ids=lambda command: command[0],
)
def test_the_runtime_processes_load_numpy_on_one_blas_thread(
    tmp_path: Path, command: list[str]
) -> None:
    unset = {"OPENBLAS_NUM_THREADS": None, "GOTO_NUM_THREADS": None, "OMP_NUM_THREADS": None}
    args = [*command, "nav_3d_5", "--set", "no_such_key=1"]
    if command[0] == "record":
        args += ["--out", str(tmp_path / "run")]
    report = json.loads(probe(_PROBE, *args, env=unset, timeout=120).strip().splitlines()[-1])
    assert report == {"code": 2, "threads": 1, "left": None, "numpy": True}
