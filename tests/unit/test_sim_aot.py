"""The kernels compiled ahead of time (``swarmnet.sim.aot``) fly exactly as numba's JIT twins
and the interpreted functions, load without numba, check their arguments' types, and give way
to the JIT path when missing, stale or broken."""

from __future__ import annotations

import contextlib
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from probes import probe_json

from swarmnet import aot_modules
from swarmnet.record import text_compiled
from swarmnet.sim import aot, compiled, flock_compiled

ROOT = Path(__file__).resolve().parents[2]

# Each case: world, UAVs, duration, fidelity, overrides; recorded to run.mcap. The 300-UAV
# case reaches the recorder's twins (text_compiled.MIN_COMPILED) and the FCL-field hits.
CASES = [
    ("forest9_3d", None, 6.0, "kinematic", []),
    ("wall_3d_6", None, 6.0, "kinematic", []),
    ("gap_3d_narrow_5", None, 6.0, "kinematic", []),
    ("forest_goal_planar", None, 6.0, "kinematic", []),
    ("nav_3d_5", 300, 1.0, "kinematic",
     ["groups.0.spread_m=38.73", "goal.tolerance_m=38.73", "radio.range_m=20"]),
    ("forest9_3d", None, 1.5, "multirotor", []),
]  # fmt: skip

PROBE = """
import hashlib, json, sys, tempfile
from pathlib import Path
from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder
from swarmnet.sim import aot, compiled
from swarmnet.sim.batch import simulate
out = []
for world, uavs, duration, fidelity, overrides in json.loads(sys.argv[1]):
    scenario = load_scenario(f"worlds/{world}.toml", uavs=uavs, duration_s=duration,
                             fidelity=fidelity, overrides=overrides)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.mcap"
        with RunRecorder(path, scenario.meta()) as recorder:
            result = simulate(scenario, recorder=recorder)
        mcap = hashlib.sha256(path.read_bytes()).hexdigest()
    metrics = json.dumps(result.metrics, sort_keys=True, default=repr)
    out.append([hashlib.sha256(metrics.encode()).hexdigest(), mcap])
signatures = {name: [[str(t) for t in s] for s in twin.signatures]
              for made in compiled._MADE.values() for name, twin in made.items()
              if hasattr(twin, "signatures")}
print(json.dumps({"runs": out, "numba": "numba" in sys.modules, "mismatches": aot.MISMATCHES,
                  "aot": sorted(k for k, v in aot._LOADED.items() if v is not None),
                  "signatures": signatures}))
"""


def built() -> None:
    """Build the families missing (``scripts/_venv.sh`` has built them: nothing to do)."""
    from swarmnet.sim import aot_build

    for family in aot_build.stale():
        aot_build.build(family)


def run(mode: str) -> dict[str, object]:
    report: dict[str, object] = probe_json(
        PROBE, json.dumps(CASES), env={"SWARMNET_JIT": mode}, timeout=600
    )
    return report


needs_numba = pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed")


@needs_numba
def test_ahead_of_time_equals_the_jit_and_the_interpreted_functions() -> None:
    """The same metrics.json and run.mcap bytes on kinematic worlds (closed-form and FCL
    fields, planar, 300 UAVs) and a multirotor one; no numba imported, every family loaded
    ahead of time, no call off its declared types, and every signature numba's JIT compiles
    on these runs is the one declared (``aot.FAMILIES``)."""
    from swarmnet.sim import aot_build

    built()
    ahead, jit, interpreted = run("1"), run("jit"), run("0")
    assert ahead["runs"] == jit["runs"] == interpreted["runs"]
    assert ahead["numba"] is False and jit["numba"] is True
    assert ahead["aot"] == sorted(aot.FAMILIES) and jit["aot"] == []
    assert ahead["mismatches"] == {} and jit["mismatches"] == {}
    declared = {
        name: [str(aot_build.numba_type(kind)) for kind in kinds]
        for _module, entries in aot.FAMILIES.values()
        for name, kinds in entries.items()
    }
    seen = jit["signatures"]
    assert isinstance(seen, dict)
    for name, want in declared.items():
        for signature in seen[name]:
            # A declared "A" array takes any order, a "C" one is what the JIT compiled.
            pairs = zip(signature, want, strict=True)
            assert [d if d.endswith(" A)") else s for s, d in pairs] == want


def test_a_missing_or_stale_module_leaves_the_jit_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARMNET_AOT_DIR", str(tmp_path))
    monkeypatch.delenv("SWARMNET_JIT", raising=False)
    aot.forget()
    try:
        assert not aot.available(flock_compiled.FAMILY)
        assert aot.load(flock_compiled.FAMILY) is None
        # A module from other sources (or versions) sits under another key: not taken.
        path = aot.module_path("flock", flock_compiled.FAMILY)
        stale = tmp_path / "flock-0123456789abcdef" / path.name
        stale.parent.mkdir()
        stale.write_bytes(b"not this key")
        aot.forget()
        assert aot.load(flock_compiled.FAMILY) is None
        # One under the right key that does not load (broken, truncated): the JIT path.
        path.parent.mkdir()
        path.write_bytes(b"\x7fELF broken")
        aot.forget()
        assert aot.available(flock_compiled.FAMILY)
        assert aot.load(flock_compiled.FAMILY) is None
        # A newer numba changes the key.
        monkeypatch.setattr(aot_modules, "numba_version", lambda: "99.0")  # the key's loader
        aot.forget()
        assert aot.module_path("flock", flock_compiled.FAMILY) != path
    finally:
        aot.forget()


def test_the_jit_setting_turns_it_off(monkeypatch: pytest.MonkeyPatch) -> None:
    for value in ("0", "jit"):
        monkeypatch.setenv("SWARMNET_JIT", value)
        aot.forget()
        assert not aot.available(flock_compiled.FAMILY)
        assert aot.load(flock_compiled.FAMILY) is None
    aot.forget()


@needs_numba
def test_an_argument_off_its_type_runs_interpreted(monkeypatch: pytest.MonkeyPatch) -> None:
    """pycc's modules check only an array's item size: the guard sends anything else to
    the interpreted function (the same result) and counts it."""
    built()
    monkeypatch.setenv("SWARMNET_JIT", "1")
    aot.forget()
    made = aot.load(text_compiled.FAMILY)
    assert made is not None
    contains = made["contains_dense"]
    keys, values = np.array([3, 1 << 32, 7], np.int64), np.array([7, 9], np.int64)
    want = text_compiled.contains_dense(keys, values, 10)
    monkeypatch.setattr(aot, "MISMATCHES", {})
    assert contains(keys, values, 10).tolist() == want.tolist()
    assert aot.MISMATCHES == {}
    wrong = [
        (keys.astype(np.float64), values, 10),  # the same item size, other dtype
        (keys.reshape(1, 3), values, 10),  # more dimensions
        (np.repeat(keys, 2)[::2], values, 10),  # not C-ordered
        (keys, values, True),  # bool for int
        (keys, values, 10.0),  # float for int
    ]
    for args in wrong:
        aot.MISMATCHES.clear()
        # The interpreted function may refuse it: the point is that it ran, not the module.
        with contextlib.suppress(TypeError, IndexError, ValueError):
            contains(*args)
        assert aot.MISMATCHES == {"contains_dense": 1}, args
    aot.forget()


@needs_numba
def test_the_modules_hold_no_fused_multiply_add() -> None:
    """Built for a generic x86-64 CPU (no FMA instructions): a contraction a * b + c would
    round once instead of twice (see ``test_flight_kernel``'s check of the JIT code)."""
    built()
    if shutil.which("objdump") is None:
        pytest.skip("objdump not installed")
    for family in aot.FAMILIES:
        from swarmnet.sim import aot_build

        path = aot.module_path(family, aot_build.family_functions(family))
        text = subprocess.run(
            ["objdump", "-d", "--no-show-raw-insn", str(path)],
            capture_output=True, text=True, timeout=120, check=True,
        ).stdout  # fmt: skip
        assert "mulsd" in text  # the module's arithmetic is there
        assert "fmadd" not in text and "fmsub" not in text and "fnmadd" not in text, family
        if family == "flight":
            assert "sqrtsd" in text


def test_the_key_follows_the_sources_and_versions(monkeypatch: pytest.MonkeyPatch) -> None:
    key = aot.key(flock_compiled.FAMILY)
    assert key == aot.key(flock_compiled.FAMILY)
    assert key != aot.key(text_compiled.FAMILY)
    monkeypatch.setattr(np, "__version__", "0.0")
    assert aot.key(flock_compiled.FAMILY) != key
