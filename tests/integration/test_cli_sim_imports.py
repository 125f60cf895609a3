"""``swarm sim`` imports only what the run uses: its start-up is most of a short run's time.

A kinematic run never solves a QP (osqp), a multirotor run loads only OSQP's extension (not
scipy.sparse and jinja2, which the osqp package's Python layer imports), a swarm of up to 256
needs neither a KD-tree nor the sparse graph algorithms (scipy), ``--quiet`` draws nothing
(rich), and a plain run has no figures (matplotlib), no bus (zenoh) and no live view
(foxglove). Each module is ~20-300 ms of start-up (``benchmarks/bench_cli_sim.py``).
With compiling on (the default)
the run loads Algorithm 1 compiled, so numba, but not the ``scipy.linalg`` and cffi that
numba would import for BLAS and cffi functions (``swarmnet.sim.compiled.numba_ready``); with
``SWARMNET_JIT=0`` numba is not imported either.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from probes import probe, probe_json

# Runs `swarm sim` in this fresh interpreter, then prints the top-level packages it imported.
PROBE = """
import json, sys
import cli.main
code = cli.main.main(sys.argv[1:])
print(json.dumps({"code": code, "modules": sorted(sys.modules)}))
"""

NEVER_FOR_A_KINEMATIC_RUN = {"osqp", "scipy.sparse", "rich", "matplotlib", "zenoh", "foxglove"}
NEVER_FOR_A_KINEMATIC_RUN |= {"importlib.metadata"}  # mcap.writer's version look-up (record)
NEVER_FOR_ANY_SIM_RUN = {"logging", "numpy.ma", "numpy.random"}
"""Start-up no ``swarm sim`` needs (~10-40 ms each): nothing logs (the runtime's processes
do), ``order``'s counts are found without ``np.unique`` (which imports numpy.ma), and the
odometry's blocks come from each UAV's own ``random.Random`` (``swarmnet.sim.odometry``)."""
NEVER_FOR_A_KINEMATIC_RUN |= NEVER_FOR_ANY_SIM_RUN

SWARMNET_NOT_FOR_A_KINEMATIC_RUN = {
    "swarmnet.node",  # the UAV process's node and agents: the batch engine has its tables
    "swarmnet.core.agent",
    "swarmnet.core.column_agent",
    "swarmnet.core.batch_flight",  # the flight stack's arrays and kernels: multirotor only
    "swarmnet.sim.flight_compiled",
    "swarmnet.core.flight",  # the stack itself: a scenario holds FlightParams alone
    "swarmnet.core.mpc",
    "swarmnet.core.mpc_axis",
    "swarmnet.core.mpc_osqp",
    "swarmnet.transport.codec",  # only for a frame that fails its check
    "swarmnet.transport.messages",  # the check needs the ids alone (transport.ids)
    "swarmnet.record.reader",  # a run that records does not read
}
"""swarmnet's own modules a kinematic ``swarm sim --out`` leaves alone (~1-2 ms each)."""


def imported(*args: str, jit: bool = True) -> set[str]:
    """Modules and top-level packages a ``swarm`` process with ``args`` imported (it must
    exit 0)."""
    report = probe_json(PROBE, *args, env=None if jit else {"SWARMNET_JIT": "0"}, timeout=120)
    assert report["code"] == 0
    names = set(report["modules"])
    return names | {m.partition(".")[0] for m in names}


@pytest.mark.parametrize("jit", [False, True])
def test_kinematic_sim_imports_no_heavy_module_it_does_not_use(tmp_path: Path, jit: bool) -> None:
    out = tmp_path / "run"
    modules = imported(
        "sim", "forest9_3d", "--duration", "2", "--quiet", "--out", str(out), jit=jit
    )
    assert {"numpy", "fcl", "mcap", "zstandard"} <= modules  # what it does use
    assert (out / "run.mcap").stat().st_size > 0
    assert modules.isdisjoint(NEVER_FOR_A_KINEMATIC_RUN), modules & NEVER_FOR_A_KINEMATIC_RUN
    assert modules.isdisjoint({"scipy", "cffi"}), modules & {"scipy", "cffi"}
    assert modules.isdisjoint(SWARMNET_NOT_FOR_A_KINEMATIC_RUN), (
        modules & SWARMNET_NOT_FOR_A_KINEMATIC_RUN
    )
    if not jit:
        assert "numba" not in modules
    # The other commands' parsers and modules are not built for `swarm sim` (cli.main).
    assert modules.isdisjoint({"cli.runtime_cmds", "cli.sweep_cmd", "cli.replay_cmd"})


def test_a_swarm_of_100_imports_no_scipy(tmp_path: Path) -> None:
    """Its close pairs come from our grid (``core.pairs``), its reach graph's components from
    numpy's hooking (``graph_metrics``): scipy's KD-tree and csgraph were 0.14-0.18 s of a
    100-UAV ``swarm sim``'s start-up. 5 s: the final quarter's reach graphs are reduced."""
    modules = imported(
        "sim", "forest9_3d", "--uavs", "100", "--duration", "5", "--set",
        "groups.0.spread_m=16.67", "--set", "forest.clear_m=26.67", "--quiet",
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert "numpy" in modules
    assert modules.isdisjoint({"scipy", "cffi"}), modules & {"scipy", "cffi"}
    assert modules.isdisjoint(NEVER_FOR_A_KINEMATIC_RUN), modules & NEVER_FOR_A_KINEMATIC_RUN


def test_the_sim_parser_alone_is_the_full_parser_s_sim() -> None:
    from cli.main import OWN_COMMANDS, build_parser

    argv = ["sim", "forest9_3d", "--uavs", "12", "--set", "radio.range_m=20", "--quiet"]
    assert vars(build_parser("sim").parse_args(argv)) == vars(build_parser().parse_args(argv))
    for name in OWN_COMMANDS:
        full, alone = build_parser(), build_parser(name)
        assert _sub(alone, name).format_help() == _sub(full, name).format_help()


def _sub(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            sub: argparse.ArgumentParser = action.choices[name]
            return sub
    raise AssertionError(name)


NEVER_FOR_A_MULTIROTOR_RUN = {
    "scipy", "jinja2", "osqp.interface", "rich", "matplotlib", "zenoh", "foxglove", "numba",
    *NEVER_FOR_ANY_SIM_RUN,
}  # fmt: skip
"""The planners load OSQP's extension alone (``swarmnet.core.mpc_osqp``): the osqp package's
Python layer would bring scipy.sparse and jinja2 (~50 ms of a 10 s run's ~0.5 s)."""


def test_multirotor_sim_imports_the_solver_s_extension_alone(tmp_path: Path) -> None:
    """A multirotor ``swarm sim --out`` as a user runs it (the batch engine, the flight kernel
    built ahead of time): OSQP's extension, none of scipy, jinja2 or the osqp package."""
    out = tmp_path / "run"
    modules = imported(
        "sim", "forest9_3d", "--fidelity", "multirotor", "--duration", "2", "--quiet",
        "--out", str(out),
    )  # fmt: skip
    assert {"numpy", "fcl", "mcap", "osqp.ext_builtin", "swarmnet.sim.flight_compiled"} <= modules
    assert (out / "run.mcap").stat().st_size > 0
    assert modules.isdisjoint(NEVER_FOR_A_MULTIROTOR_RUN), modules & NEVER_FOR_A_MULTIROTOR_RUN
    assert modules.isdisjoint({"cli.runtime_cmds", "cli.sweep_cmd", "cli.replay_cmd"})
    # The node and agents, MultirotorBatch (flown only without the compiled kernel), the reader.
    flown = {"swarmnet.sim.flight_compiled", "swarmnet.core.flight", "swarmnet.core.mpc"}
    others = (
        SWARMNET_NOT_FOR_A_KINEMATIC_RUN
        - flown
        - {"swarmnet.core.mpc_axis", "swarmnet.core.mpc_osqp"}
    )
    assert modules.isdisjoint(others), modules & others


@pytest.mark.slow
def test_multirotor_sim_imports_the_mpc_solver(tmp_path: Path) -> None:
    """The lazy imports still load what a run needs: the multirotor's planners use OSQP."""
    modules = imported(
        "sim", "forest9_3d", "--fidelity", "multirotor", "--duration", "2", "--quiet",
        "--engine", "reference",
    )  # fmt: skip
    assert "osqp.ext_builtin" in modules
    assert modules.isdisjoint(NEVER_FOR_A_MULTIROTOR_RUN), modules & NEVER_FOR_A_MULTIROTOR_RUN


def test_a_planner_brings_the_solver_when_it_is_made() -> None:
    """OSQP's extension comes with the first MPC planner (a multirotor's start), never at a
    first solve inside a realtime loop; importing the flight stack alone does not bring it."""
    code = (
        "import sys\n"
        "from swarmnet.core.mpc_axis import AxisPlanner\n"
        "from swarmnet.core.mpc_params import AxisLimits, MpcParams\n"
        "before = 'osqp.ext_builtin' in sys.modules\n"
        "AxisPlanner(MpcParams(), AxisLimits(2.0, 3.0, 5.0))\n"
        "print(before, 'osqp.ext_builtin' in sys.modules)\n"
    )
    assert probe(code).split() == ["False", "True"]
