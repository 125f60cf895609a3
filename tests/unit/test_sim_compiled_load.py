"""Loading numba for the simulator's families costs a short run only what they use.

numba's first compile or cache load imports ``scipy.linalg`` (for BLAS) and cffi's parser,
which no family uses (``swarmnet.sim.compiled.UNUSED_BY_FAMILIES``), and YAML, which it
parses only for a ``.numba_config.yaml`` in the working directory: ``numba_ready`` loads
numba without them, and they stay importable afterwards.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from probes import probe_json

from swarmnet.sim import aot, compiled

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, sys
import numpy as np
from swarmnet.core.params import SwarmParams
from swarmnet.sim import flock_compiled
flock = flock_compiled.make(3, None, None, (0.0, 50.0), SwarmParams())
loaded = sorted(m for m in ("scipy", "cffi", "yaml") if m in sys.modules)
import scipy.linalg, cffi, yaml  # still importable after numba loaded without them
after = sys.modules["scipy"] is not None
print(json.dumps({"made": flock is not None, "loaded": loaded, "after": after}))
"""


@pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0")
def test_numba_loads_its_kernels_without_scipy_and_cffi() -> None:
    # numba's twins, not those built ahead of time
    report = probe_json(PROBE, env={"SWARMNET_JIT": "jit"}, timeout=300)
    assert report == {"made": True, "loaded": [], "after": True}


def test_the_engine_is_chosen_by_the_run_s_size(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """Unset ``SWARMNET_JIT``: a kinematic run below ``COMPILED_FROM_UAV_LOOPS`` UAV-loops is
    interpreted, one above it compiled, a multirotor one always; ``1`` compiles and ``0``
    interprets whatever the size; with the kernel built ahead of time every run is compiled."""
    from swarmnet.config import load_scenario
    from swarmnet.scenario import Scenario
    from swarmnet.sim import flock_compiled

    def scenario(uavs: int, duration_s: float, fidelity: str = "kinematic") -> Scenario:
        return load_scenario(
            ROOT / "worlds" / "boids_3d_4.toml", uavs=uavs, duration_s=duration_s,
            fidelity=fidelity,
        )  # fmt: skip

    # Without modules built ahead of time (swarmnet.sim.aot): numba's loading to repay.
    monkeypatch.setenv("SWARMNET_AOT_DIR", str(tmp_path))
    aot.forget()
    small, large = scenario(4, 20.0), scenario(12, 120.0)
    limit = flock_compiled.COMPILED_FROM_UAV_LOOPS
    assert len(small.uav_ids) * small.loops < limit <= len(large.uav_ids) * large.loops
    worth = flock_compiled.worth_compiling
    monkeypatch.delenv("SWARMNET_JIT", raising=False)
    on = compiled.enabled()
    assert not worth(small) and worth(large) is on
    assert worth(scenario(4, 20.0, "multirotor")) is on
    monkeypatch.setenv("SWARMNET_JIT", "1")
    assert worth(small) is on
    monkeypatch.setenv("SWARMNET_JIT", "0")
    assert not worth(large) and not worth(scenario(4, 20.0, "multirotor"))
    # Built ahead of time: nothing to load, every run compiled (unless SWARMNET_JIT=0).
    monkeypatch.setattr(aot, "available", lambda functions: True)
    monkeypatch.delenv("SWARMNET_JIT")
    assert worth(small) is on
    aot.forget()


SMALL_RUN = """
import json, sys
from swarmnet.config import load_scenario
from swarmnet.sim import simulate
result = simulate(load_scenario("worlds/forest9_3d.toml", duration_s=10.0))
print(json.dumps({"numba": "numba" in sys.modules, "sha": result.metrics["trajectory_sha256"]}))
"""


def _small_run(jit: str | None) -> dict[str, object]:
    # numba's JIT only: no modules built ahead of time
    env = {"SWARMNET_JIT": jit, "SWARMNET_AOT_DIR": os.devnull}
    report: dict[str, object] = probe_json(SMALL_RUN, env=env, timeout=300)
    return report


@pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0")
def test_a_small_run_does_not_load_numba_and_flies_the_same() -> None:
    """forest9_3d for 10 s (900 UAV-loops): interpreted, numba never imported, and the same
    trajectory as the run compiled by numba's JIT (``SWARMNET_JIT=jit``); without modules
    built ahead of time (``swarmnet.sim.aot``, which would compile it with no numba)."""
    auto, forced = _small_run(None), _small_run("jit")
    assert auto["numba"] is False and forced["numba"] is True
    assert auto["sha"] == forced["sha"]
