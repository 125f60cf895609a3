"""A UAV process's Algorithm 1 through the flock family built ahead of time, when it is there.

``swarm sim`` steps every UAV with ``flock_kernel.swarm_step`` compiled, the twin bit for bit
of the ``flocking.swarm_step`` a UAV process ran in plain Python; ``swarmnet.sim.aot`` builds
it ahead of time (``scripts/_venv.sh``) into the flock family's extension module, which
loads with numpy only. A UAV process loads that module once and steps through its
``step_fleet`` for itself alone (``swarmnet.core.kernel_step``): the same bits, a fraction of
the interpreter's work a loop (docs/benchmarks.md, "The UAV's step through the compiled
kernel").

Only the module built ahead of time, never numba: a UAV process must not import numba (its
import alone is ~0.2 s, docs/benchmarks.md) nor compile. No module for the current sources,
or ``SWARMNET_JIT=0`` or ``jit``, and the UAV steps in Python as before.

This module cannot import ``swarmnet.sim`` (which imports the recorder and mcap, kept out of
UAV processes: ``tests/unit/test_layers.py``), so it names the flock family's source files
itself (:data:`FLOCK_SOURCES`); ``tests/unit/test_uav_kernel.py`` holds them to
``swarmnet.sim.aot``'s key for ``flock_compiled.FAMILY``, so the two find the same module.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from swarmnet import aot_modules
from swarmnet.core.agent import SwarmAgent
from swarmnet.core.kernel_step import KernelStep

FAMILY = "flock"
"""The family whose ``step_fleet`` the UAV calls (``swarmnet.sim.aot.FAMILIES``)."""

FLOCK_SOURCES = (
    "core/flock_kernel.py",
    "core/neighbour_kernel.py",
    "core/obstacle_kernel.py",
    "sim/flock_compiled.py",
    "sim/hit_kernel.py",
)
"""The files of ``swarmnet.sim.flock_compiled.FAMILY``'s functions, under ``swarmnet/``."""

_PACKAGE = Path(__file__).resolve().parent.parent
_LOADED: list[Callable[..., Any] | None] = []


def module_path() -> Path:
    """Where the flock family's module built from the current sources is (or would be)."""
    return aot_modules.module_path_of(FAMILY, (str(_PACKAGE / f) for f in FLOCK_SOURCES))


def step_fleet() -> Callable[..., Any] | None:
    """The flock module's ``step_fleet`` (loaded once per process), or None: no module for
    the current sources, or ``SWARMNET_JIT`` says ``0`` or ``jit``."""
    if not aot_modules.allowed():
        return None
    if not _LOADED:
        module = aot_modules.load_module(FAMILY, module_path())
        _LOADED.append(None if module is None else getattr(module, "step_fleet", None))
    return _LOADED[0]


def kernel_for(agent: SwarmAgent) -> KernelStep | None:
    """A ``KernelStep`` for ``agent``'s field, goal and altitude limits, or None (no module:
    ``agent`` keeps ``flocking.swarm_step``)."""
    kernel = step_fleet()
    if kernel is None:
        return None
    return KernelStep(kernel, agent.field, agent.goal, agent.altitude_limits)


def forget() -> None:
    """Drop the loaded entry point (tests: the next call looks again)."""
    _LOADED.clear()
