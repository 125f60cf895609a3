"""A UAV process finds the flock module ``swarm sim`` built, and loads it without numba."""

from __future__ import annotations

from pathlib import Path

import pytest
from probes import probe

from swarmnet.runtime import uav_kernel
from swarmnet.sim import aot, flock_compiled

ROOT = Path(__file__).resolve().parents[2]


def test_the_uav_looks_where_swarm_sim_builds() -> None:
    """The same file, so the same key: ``FLOCK_SOURCES`` are the family's files."""
    assert uav_kernel.module_path() == aot.module_path("flock", flock_compiled.FAMILY)
    files = {Path(f).resolve() for f in map(aot.inspect.getfile, flock_compiled.FAMILY)}
    package = ROOT / "swarmnet"
    assert files == {package / f for f in uav_kernel.FLOCK_SOURCES}


@pytest.mark.parametrize("mode", ["0", "jit"])
def test_swarmnet_jit_0_or_jit_keeps_the_python_step(
    mode: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARMNET_JIT", mode)
    uav_kernel.forget()
    try:
        assert uav_kernel.step_fleet() is None
    finally:
        uav_kernel.forget()


def test_no_module_keeps_the_python_step(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SWARMNET_AOT_DIR", str(tmp_path))
    uav_kernel.forget()
    try:
        assert not uav_kernel.module_path().exists()
        assert uav_kernel.step_fleet() is None
    finally:
        uav_kernel.forget()


_PROCESS = """
import json, sys
from swarmnet.config import load_scenario
from swarmnet.runtime.uav import UavProcess
from swarmnet.runtime.uav_config import UavConfig
from swarmnet.transport.memory import MemoryBus

for uavs, lockstep in ((40, False), (5, False), (5, True)):
    scenario = load_scenario("worlds/forest9_3d.toml", uavs=uavs, duration_s=1.0)
    uav = UavProcess(scenario, 0, MemoryBus(), UavConfig(run="k", lockstep=lockstep))
    print(type(uav.node.agent).__name__, uav.node.agent.kernel is not None)
print(json.dumps(["numba" in sys.modules, "llvmlite" in sys.modules]))
"""


def test_a_uav_process_steps_compiled_without_numba() -> None:
    """Realtime (column and dict agents) and lockstep UAVs get the kernel when the module is
    built, and none of them imports numba or llvmlite."""
    if uav_kernel.step_fleet() is None:
        pytest.skip("the flock family is not built ahead of time here")
    lines = probe(_PROCESS).strip().splitlines()
    assert lines == ["ColumnAgent True", "SwarmAgent True", "SwarmAgent True", "[false, false]"]
