"""The compiled twin of the flight stack gives the interpreted one's bits, on every world.

A UAV process flies ``MultirotorVehicle`` (``swarmnet.core.flight_kernel.fly_steps`` run by
Python); ``swarm sim`` flies ``CompiledFlight`` (the same functions compiled by numba). Both
must give the same bytes (a ``-0.0`` for a ``+0.0`` fails): every world's vehicles from their
spawn points through swarm-like commands, with gusts, and ``fly_steps`` itself from random
states (saturated mixers, plans run out, integrals at their limits). Also: the compiled code
has no fused multiply-add, the fallback without numba is the interpreted flight, and the
UAV process's modules do not import numba.
"""

from __future__ import annotations

import functools
import math
import struct
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from probes import probe

from swarmnet.config import load_scenario
from swarmnet.core import flight_kernel
from swarmnet.core.flight import FlightParams, MultirotorVehicle
from swarmnet.core.types import Vec3
from swarmnet.node import make_vehicle
from swarmnet.scenario import Scenario
from swarmnet.sim import compiled, flight_compiled, simulate
from swarmnet.sim.flight_compiled import CompiledFlight

ROOT = Path(__file__).resolve().parents[2]
WORLDS = sorted((ROOT / "worlds").glob("*.toml"))

pytestmark = pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed")


@functools.cache
def twins() -> dict[str, Any]:
    made = compiled.twins(flight_compiled.FAMILY)
    assert made is not None
    return made


def bits(values: Any) -> bytes:
    """The exact bytes of some floats (tells -0.0 from +0.0, and every NaN apart)."""
    flat = np.asarray(values, np.float64).ravel()
    return struct.pack(f"{flat.size}d", *flat.tolist())


def body_bits(v: MultirotorVehicle) -> bytes:
    b = v.body
    return bits([*b.as_tuple(), *b.gust, *v.controller.integral, v.controller.last_thrust,
                 *v.mpc.kernel_state()[0]])  # fmt: skip


def flight_bits(f: CompiledFlight, i: int) -> bytes:
    return bits([*f.bodies[i], *f.gusts[i], *f.integrals[i], f.thrusts[i], *f.refs[i]])


def command(start: Vec3, loop: int, i: int) -> tuple[Vec3, Vec3]:
    """A swarm-like command: a moving setpoint that turns; now and then a stop."""
    heading = 0.3 * loop + 0.7 * i
    speed = 0.0 if (loop + i) % 7 == 3 else 1.0 + 0.6 * (i % 4)
    vel = (speed * math.cos(heading), speed * math.sin(heading), 0.4 * math.sin(0.5 * loop))
    target = (start[0] + 0.2 * loop * vel[0], start[1] + 0.2 * loop * vel[1], start[2] + 0.1 * i)
    return target, vel


def fly_both(scenario: Scenario, loops: int) -> None:
    """Fly the scenario's vehicles interpreted and compiled; assert equal bytes each loop."""
    ids, starts = scenario.uav_ids, scenario.initial_positions
    alone = [make_vehicle(scenario, u, p) for u, p in zip(ids, starts, strict=True)]
    fleet = [make_vehicle(scenario, u, p) for u, p in zip(ids, starts, strict=True)]
    fly = flight_compiled.kernel()
    assert fly is not None
    flight = CompiledFlight(fleet, fly)  # type: ignore[arg-type]
    dt = scenario.swarm.loop_period_s
    for loop in range(loops):
        commands = [command(p, loop, i) for i, p in enumerate(starts)]
        for v, (target, vel) in zip(alone, commands, strict=True):
            v.fly_to(target, vel)  # type: ignore[attr-defined]
            v.advance(dt)
        if loop % 2:  # what swarm sim calls (Fleet.fly), and one by one
            flight.fly_all(np.array([c[0] for c in commands]), np.array([c[1] for c in commands]))
        else:
            for i, (target, vel) in enumerate(commands):
                flight.fly_to(i, target, vel)
        flight.advance(dt)
        for i, v in enumerate(alone):
            assert flight_bits(flight, i) == body_bits(v), f"UAV {i}, loop {loop}"  # type: ignore[arg-type]


def test_fly_all_refuses_a_non_finite_command_as_fly_to_does() -> None:
    scenario = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", fidelity="multirotor")
    ids, starts = scenario.uav_ids, scenario.initial_positions
    fly = flight_compiled.kernel()
    assert fly is not None
    fleet = [make_vehicle(scenario, u, p) for u, p in zip(ids, starts, strict=True)]
    flight = CompiledFlight(fleet, fly)  # type: ignore[arg-type]
    targets, velocities = np.array(starts, np.float64), np.zeros((len(ids), 3))
    velocities[2, 1] = math.nan
    with pytest.raises(ValueError, match="velocity: must be finite"):
        flight.fly_all(targets, velocities)
    assert fleet[1].mpc.goal_velocity == (0.0, 0.0, 0.0)  # those before it took theirs


@pytest.mark.parametrize("path", WORLDS, ids=lambda p: p.stem)
def test_compiled_flight_is_the_interpreted_flight_on_every_world(path: Path) -> None:
    fly_both(load_scenario(path, fidelity="multirotor"), loops=12)


def test_compiled_flight_with_gusts_and_steady_wind() -> None:
    scenario = load_scenario(
        ROOT / "worlds" / "forest9_3d.toml",
        fidelity="multirotor",
        overrides=["flight.wind.gust_std=1.2", "flight.wind.steady=[1.5, -0.5, 0.3]"],
    )
    fly_both(scenario, loops=15)


def test_a_second_flight_keeps_the_bits_when_loaded_from_the_cache() -> None:
    # The kernel of this process may come from the disk cache: it must fly the same.
    fly_both(load_scenario(ROOT / "worlds" / "nav_3d_5.toml", fidelity="multirotor"), loops=5)


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)
small = st.floats(-30.0, 30.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    position=st.tuples(finite, finite, finite),
    velocity=st.tuples(small, small, small),
    quaternion=st.tuples(*(st.floats(-1.0, 1.0) for _ in range(4))),
    rates=st.tuples(small, small, small),
    motors=st.tuples(*(st.floats(0.0, 1500.0) for _ in range(4))),
    integral=st.tuples(small, small, small),
    ref=st.tuples(*(st.floats(-50.0, 50.0) for _ in range(9))),
    plan=st.lists(st.floats(-200.0, 200.0), min_size=6, max_size=6),
    plan_age=st.floats(0.0, 2.0),
    gust=st.tuples(small, small, small),
    steps=st.integers(0, 25),
    seed=st.integers(0, 2**16),
)
def test_fly_steps_compiled_is_bit_identical_from_random_states(
    position: Vec3, velocity: Vec3, quaternion: tuple[float, ...], rates: Vec3,
    motors: tuple[float, ...], integral: Vec3, ref: tuple[float, ...], plan: list[float],
    plan_age: float, gust: Vec3, steps: int, seed: int,
) -> None:  # fmt: skip
    norm = math.sqrt(sum(q * q for q in quaternion))
    q = (1.0, 0.0, 0.0, 0.0) if norm < 1e-3 else tuple(c / norm for c in quaternion)
    body = (*position, *velocity, *q, *rates, *motors)
    params = FlightParams(preset="fast")
    vehicle = MultirotorVehicle(params, (0.0, 0.0, 5.0), seed)
    kb, kc, km = vehicle.constants
    km = (0.1, *km[1:4], 0.9, 0.7, *km[6:])  # short segments: the plan runs out; gusts on
    draws = np.random.default_rng(seed).normal(size=3 * steps)
    plans = [plan[0:2], plan[2:4], plan[4:6]]
    clock = (plan_age, 0.3, 1.0)
    want = flight_kernel.fly_steps(
        steps, body, gust, draws.tolist(), integral, ref, clock, plans, kb, kc, km
    )
    got = twins()["fly_steps"](
        steps, body, gust, draws, integral, ref, clock, np.array(plans), kb, kc, km
    )
    assert got[0] == want[0]
    for g, w in zip(got[1:], want[1:], strict=True):
        assert bits(g) == bits(w)


def test_the_compiled_code_has_no_fused_multiply_add() -> None:
    # Compiled afresh (cached code cannot be inspected): a contraction a * b + c -> fma
    # rounds once instead of twice and would break the bits. The CPU here has FMA.
    fk = flight_kernel
    arithmetic = [fk.forcing, fk.deriv, fk.rotor_step, fk.extremes, fk.mix, fk.control, fk.rotation]
    fresh = compiled.twins(arithmetic, cache=False)  # fly_steps only calls these and adds
    assert fresh is not None
    vehicle = MultirotorVehicle(FlightParams(), (0.0, 0.0, 5.0), 1)
    body, gust, _draws, integral, ref, _clock, _plans = vehicle.kernel_inputs(0)
    kb, kc, _km = vehicle.constants
    out = fresh["control"](body, ref, (0.5, -0.5, 0.1), integral, 0.005, kc)
    fresh["rotor_step"](body, out[:4], gust, kb)
    assembly = "\n".join(
        text for name in ("control", "rotor_step") for text in fresh[name].inspect_asm().values()
    )
    assert "sqrtsd" in assembly or "sqrtpd" in assembly  # the asm is the flight's
    assert "fmadd" not in assembly and "fmsub" not in assembly and "fnmadd" not in assembly


def test_without_numba_the_simulator_flies_interpreted(monkeypatch: pytest.MonkeyPatch) -> None:
    path = ROOT / "worlds" / "forest9_3d.toml"
    scenario = load_scenario(path, fidelity="multirotor", duration_s=1.0)
    fast = simulate(scenario).metrics["trajectory_sha256"]
    monkeypatch.setenv("SWARMNET_JIT", "0")
    assert not compiled.enabled() and compiled.twins(flight_compiled.FAMILY) is None
    assert flight_compiled.kernel() is None
    assert simulate(scenario).metrics["trajectory_sha256"] == fast


def test_the_cache_key_follows_every_file_of_the_family(tmp_path: Path) -> None:
    for name in ("a", "b"):
        (tmp_path / f"fam_{name}.py").write_text(f"def {name}(x):\n    return x + 1.0\n")
    sys.path.insert(0, str(tmp_path))
    try:
        import fam_a  # type: ignore[import-not-found]
        import fam_b  # type: ignore[import-not-found]

        key = compiled.family_key([fam_a.a, fam_b.b], "0")
        (tmp_path / "fam_b.py").write_text("def b(x):\n    return x + 2.0\n")
        assert compiled.family_key([fam_a.a, fam_b.b], "0") != key
        assert compiled.family_key([fam_a.a, fam_b.b], "1") != compiled.family_key(
            [fam_a.a, fam_b.b], "0"
        )
    finally:
        sys.path.remove(str(tmp_path))


def test_the_cache_is_where_it_says_and_tells_whether_a_family_compiled(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARMNET_JIT_CACHE", str(tmp_path / "cache"))
    (tmp_path / "fam_c.py").write_text("def triple(x):\n    return 3.0 * x\n")
    sys.path.insert(0, str(tmp_path))
    try:
        import fam_c  # type: ignore[import-not-found]

        assert not compiled.is_cached([fam_c.triple], "triple")
        made = compiled.twins([fam_c.triple])
        assert made is not None and made["triple"](2.0) == 6.0
        assert compiled.is_cached([fam_c.triple], "triple")
        assert (tmp_path / "cache").is_dir()
    finally:
        sys.path.remove(str(tmp_path))


def test_a_uav_process_does_not_import_numba() -> None:
    code = (
        "import sys; import swarmnet.runtime.uav, swarmnet.core.flight, swarmnet.node; "
        "from swarmnet.core.flight import FlightParams, MultirotorVehicle; "
        "v = MultirotorVehicle(FlightParams(), (0.0, 0.0, 5.0), 1); v.advance(0.1); "
        "print('numba' in sys.modules)"
    )
    assert probe(code, env={"SWARMNET_JIT": "1"}).strip() == "False"
