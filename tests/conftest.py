"""Shared fixtures for tests that start real processes, and the suite's hypothesis profiles.

Every process is started in a new session, killed and waited for in ``finally`` (its whole
tree: ``swarm run`` starts its children in sessions of their own, so a process-group kill
would miss them), and every wait has a timeout.

Hypothesis: with ``CI`` set (any value but empty, ``0`` or ``false``) the ``ci`` profile is
loaded: derandomized (every CI run draws the same examples, so a red CI is a real regression
and not a new random case), no example database, no deadline and no ``too_slow`` health check
(a loaded 2-core machine must not fail a test for its speed); a failure prints its
reproduction blob; and every ``swarmnet`` and ``cli`` module is imported first
(``import_the_project``), so the examples do not depend on which tests a worker ran before.
Without ``CI`` the default profile stays random, so a developer's runs keep finding new
cases. ``HYPOTHESIS_PROFILE=ci`` (or ``default``) chooses explicitly.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

ROOT = Path(__file__).resolve().parent.parent

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)


def hypothesis_profile(environ: Mapping[str, str]) -> str:
    """The hypothesis profile for an environment: ``HYPOTHESIS_PROFILE`` if set, else ``ci``
    when ``CI`` is set (CI services set ``CI=true``), else ``default``."""
    chosen = environ.get("HYPOTHESIS_PROFILE", "").strip()
    if chosen:
        return chosen
    ci = environ.get("CI", "").strip().lower()
    return "ci" if ci not in ("", "0", "false", "no") else "default"


# Loaded before any test module is imported, so every @settings(...) inherits from it.
settings.load_profile(hypothesis_profile(os.environ))

# The suite's runs are short: compiled anyway (as a long run is), so that every lockstep ==
# sim and engine test also holds the compiled path (sim/flock_compiled.worth_compiling).
os.environ.setdefault("SWARMNET_JIT", "1")


def import_the_project() -> int:
    """Import every module of ``swarmnet`` and ``cli`` (``__main__`` aside); how many.

    Why, for the ``ci`` profile: besides its own, hypothesis draws the literal constants of the
    project's modules that the process has imported when a test starts (its "local constants",
    ``hypothesis.internal.conjecture.providers``). Which those are depended on the tests xdist
    had given the worker before, so the derandomized profile drew other examples in other
    runs: ``test_step_is_finite_and_bounded`` made 56 obstacle queries in a fresh process and
    116 other ones after a unit test of the simulator; with everything imported first, 100
    queries, the same points, alone or after any other tests (measured by hashing them). It
    also drew points on a cylinder's axis, where FCL took 1-6 s a query (up to 98 s for the
    test) until that zone went to the closed form (``geometry.near_axis``).
    Their heavy libraries (numba, scipy, matplotlib, foxglove) are imported lazily, by calls;
    all of it costs a worker ~0.7 s.
    """
    import importlib
    import pkgutil

    import cli
    import swarmnet

    count = 0
    for package in (swarmnet, cli):
        for module in pkgutil.walk_packages(package.__path__, f"{package.__name__}."):
            if not module.name.endswith(".__main__"):  # that one runs the command
                importlib.import_module(module.name)
                count += 1
    return count


if hypothesis_profile(os.environ) == "ci":
    import_the_project()


@pytest.fixture(autouse=True, scope="session")
def _run_credentials_under_the_session_tmp(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[None]:
    """Every ``swarm run`` a test starts keeps its run's credentials in this session's
    temporary folder (``XDG_RUNTIME_DIR``, which ``credentials.runs_root`` reads first), not
    in the machine's ``/tmp/swarmnet-<uid>``: a launcher that a test kills at teardown
    (SIGKILL) cannot remove its run's folder, and 80 such folders had piled up there
    (``ptysec-<pid>`` of test_dashboard_pty, ``nav_3d_5-<pid>``). Set for the whole session,
    so that a process a test starts by other means (a pseudo-terminal, ``subprocess``) finds
    the same runs as the launcher."""
    runtime = tmp_path_factory.mktemp("xdg-runtime")
    runtime.chmod(0o700)
    before = os.environ.get("XDG_RUNTIME_DIR")
    os.environ["XDG_RUNTIME_DIR"] = str(runtime)
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("XDG_RUNTIME_DIR", None)
        else:
            os.environ["XDG_RUNTIME_DIR"] = before


def descendants(pid: int) -> list[int]:
    """Every live descendant of ``pid`` (Linux ``/proc``), children first."""
    out: list[int] = []
    stack = [pid]
    while stack:
        parent = stack.pop()
        for task in Path(f"/proc/{parent}/task").glob("*"):
            try:
                text = (task / "children").read_text()
            except OSError:
                continue
            for child in text.split():
                out.append(int(child))
                stack.append(int(child))
    return out


def run_credentials(directory: Path, run: str, uav_ids: Sequence[int]) -> Any:
    """A fresh credentials directory for processes a test starts by hand (``RunCredentials``):
    the router gets ``--credentials <dir>``, every other command ``--credentials <dir>`` too
    (it takes its own ``<user>.json`` from it)."""
    from swarmnet.runtime.credentials import create_run_credentials

    return create_run_credentials(directory, run, uav_ids)


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object file (``metrics.json``, ``runtime.json``) as a dict."""
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def pid_alive(pid: int) -> bool:
    """True if ``pid`` exists and is not a zombie."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def wait_gone(pids: Sequence[int], timeout_s: float) -> list[int]:
    """Wait up to ``timeout_s`` for every pid to end; returns those still alive."""
    deadline = time.monotonic() + timeout_s
    alive = [p for p in pids if pid_alive(p)]
    while alive and time.monotonic() < deadline:
        time.sleep(0.02)
        alive = [p for p in alive if pid_alive(p)]
    return alive


def cmdline(pid: int) -> list[str]:
    """The argument vector of ``pid`` (empty if it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
    except OSError:
        return []


@dataclass
class SwarmProcess:
    """A ``python -m cli ...`` process under test; output goes to files in the test's dir."""

    popen: subprocess.Popen[bytes]
    stdout_path: Path
    stderr_path: Path

    @property
    def pid(self) -> int:
        return self.popen.pid

    def wait(self, timeout: float) -> int:
        return self.popen.wait(timeout=timeout)

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def signal(self, signum: int) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signum)

    def uav_pid(self, uav_id: int) -> int:
        """The pid of the ``swarm uav --id UAV_ID`` process this one started."""
        for pid in descendants(self.pid):
            argv = cmdline(pid)
            if "uav" in argv and "--id" in argv and argv[argv.index("--id") + 1] == str(uav_id):
                return pid
        raise AssertionError(f"no process for UAV {uav_id} under {self.pid}")

    def router_endpoint(self, timeout_s: float = 60.0) -> str:
        """The endpoint ``swarm run`` picked for its router (from the router's command line)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for pid in descendants(self.pid):
                argv = cmdline(pid)
                if "router" in argv and "--listen" in argv:
                    return argv[argv.index("--listen") + 1]
            time.sleep(0.05)
        raise AssertionError(f"no router under {self.pid}:\n{self.stderr()}")


def _kill_tree(proc: SwarmProcess) -> None:
    tree = descendants(proc.pid)
    for pid in [proc.pid, *tree]:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):  # nothing more we could do
        proc.popen.wait(timeout=5)
    wait_gone(tree, 5)


@pytest.fixture
def swarm_cli(tmp_path: Path) -> Iterator[Callable[..., SwarmProcess]]:
    """Start ``python -m cli ARGS`` (new session); everything it started is killed at teardown."""
    started: list[SwarmProcess] = []

    def start(*args: str, name: str | None = None) -> SwarmProcess:
        label = name or f"p{len(started)}"
        out, err = tmp_path / f"{label}.out", tmp_path / f"{label}.err"
        with out.open("wb") as fo, err.open("wb") as fe:
            popen = subprocess.Popen(
                [sys.executable, "-m", "cli", *args],
                cwd=ROOT,
                stdin=subprocess.DEVNULL,
                stdout=fo,
                stderr=fe,
                start_new_session=True,
            )
        proc = SwarmProcess(popen, out, err)
        started.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in started:
            _kill_tree(proc)


@dataclass
class SwarmOutputs:
    """A ``swarm sim`` or ``swarm run`` started with ``--out DIR``, and what it wrote there."""

    process: SwarmProcess
    out: Path

    def wait(self, timeout: float) -> int:
        """The exit code (waits at most ``timeout`` seconds)."""
        return self.process.wait(timeout=timeout)

    def finish(self, timeout: float, code: int = 0) -> SwarmOutputs:
        """Wait at most ``timeout`` seconds and assert the exit code (stderr shown if not)."""
        got = self.wait(timeout)
        assert got == code, f"exit {got}, expected {code}:\n{self.stderr()}"
        return self

    @property
    def pid(self) -> int:
        return self.process.pid

    def stderr(self) -> str:
        return self.process.stderr()

    def wait_loops(self, loops: int, timeout_s: float = 60.0) -> Any:
        """Poll the growing ``run.mcap`` until it holds ``loops`` loops (the run is under way);
        its ``RunData`` then. Fails at once if the process has ended."""
        from swarmnet.errors import ConfigError
        from swarmnet.record import read_run

        mcap = self.out / "run.mcap"
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            assert self.process.popen.poll() is None, self.stderr()
            if mcap.exists():
                try:
                    data = read_run(mcap)
                except ConfigError:  # the header is not on disk yet
                    data = None
                if data is not None and len(data.loops) >= loops:
                    return data
            time.sleep(0.3)
        raise AssertionError(f"no {loops} loops recorded in {timeout_s} s:\n{self.stderr()}")

    def metrics(self) -> dict[str, Any]:
        return read_json(self.out / "metrics.json")

    def runtime(self) -> dict[str, Any]:
        return read_json(self.out / "runtime.json")

    def recording(self) -> Any:
        """``RunData`` of ``DIR/run.mcap`` (``swarmnet.record.read_run``)."""
        from swarmnet.record import read_run

        return read_run(self.out / "run.mcap")

    def folder(self) -> Any:
        """``RunData`` of every segment in DIR as one run (``swarmnet.segments``)."""
        from swarmnet.segments import read_run_folder

        return read_run_folder(self.out)


SwarmRunner = Callable[..., SwarmOutputs]
"""What ``swarm_out`` is: start ``swarm ARGS --out <tmp>/NAME``."""
SwarmCli = Callable[..., SwarmProcess]
"""What ``swarm_cli`` is: start ``python -m cli ARGS``."""


@pytest.fixture
def swarm_out(swarm_cli: Callable[..., SwarmProcess], tmp_path: Path) -> SwarmRunner:
    """Start ``swarm COMMAND ARGS --out <tmp>/NAME`` (``swarm_cli``'s clean-up applies).

    ``swarm_out("run", "nav_3d_5", "--headless", name="run").wait(120)``, then ``.metrics()``,
    ``.runtime()``, ``.recording()``: the launch-wait-read steps every end-to-end test takes.
    """

    def start(*args: str, name: str = "launcher") -> SwarmOutputs:
        out = tmp_path / name
        return SwarmOutputs(swarm_cli(*args, "--out", str(out), name=name), out)

    return start


def run_swarm(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    """``python -m cli ARGS`` to its end (new session, text output captured)."""
    return subprocess.run(
        [sys.executable, "-m", "cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        start_new_session=True,
    )


class SolverOutage:
    """A failing MPC solver, injected through the constructor (``planner=outage.planner``).

    While ``left`` > 0 every tracker solve fails as if OSQP had not converged (the first axis
    planner asked fails and the tracker gives up that solve), one per solve.
    """

    def __init__(self) -> None:
        self.left = 0

    def fail(self, solves: int) -> None:
        """The next ``solves`` solves fail."""
        self.left = solves

    def planner(self, params: Any, limits: Any, weights: Any = None) -> Any:
        from swarmnet.core.mpc import AxisPlanner

        outage = self

        class FlakyPlanner(AxisPlanner):
            def _solve(self, q: Any, x: Any, box: Any) -> list[float] | None:
                if outage.left > 0:
                    outage.left -= 1
                    return None
                return super()._solve(q, x, box)

        return FlakyPlanner(params, limits, weights)
