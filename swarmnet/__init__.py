"""swarmnet: a decentralized UAV swarm (Boids + navigation + obstacle avoidance), scriptable.

What a script needs, importable from here::

    import swarmnet

    scenario = swarmnet.load_scenario("worlds/nav_3d_5.toml", seed=3)
    result = swarmnet.simulate(scenario)          # a SimResult: trajectory and metrics
    print(result.metrics["min_pair_distance_m"])
    run = swarmnet.read_run(Path("out/run.mcap"))  # a RunData, from swarm sim/run --out

The names are loaded on first use (PEP 562), so ``import swarmnet.core`` (what a UAV process
does) does not load the simulator, the recorder or ``mcap``.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from swarmnet.config import load_scenario
    from swarmnet.errors import (
        CodecError,
        ConfigError,
        NumericalError,
        SafetyError,
        SwarmError,
        TransportError,
    )
    from swarmnet.evaluation import compute_metrics
    from swarmnet.record import RunData, RunRecorder, read_run
    from swarmnet.scenario import Scenario
    from swarmnet.sim import SimResult, simulate

_HOMES = {
    "load_scenario": "swarmnet.config",
    "Scenario": "swarmnet.scenario",
    "simulate": "swarmnet.sim",
    "SimResult": "swarmnet.sim",
    "compute_metrics": "swarmnet.evaluation",
    "read_run": "swarmnet.record",
    "RunData": "swarmnet.record",
    "RunRecorder": "swarmnet.record",
    "SwarmError": "swarmnet.errors",
    "ConfigError": "swarmnet.errors",
    "TransportError": "swarmnet.errors",
    "CodecError": "swarmnet.errors",
    "SafetyError": "swarmnet.errors",
    "NumericalError": "swarmnet.errors",
}

__all__ = [
    "CodecError",
    "ConfigError",
    "NumericalError",
    "RunData",
    "RunRecorder",
    "SafetyError",
    "Scenario",
    "SimResult",
    "SwarmError",
    "TransportError",
    "compute_metrics",
    "load_scenario",
    "read_run",
    "simulate",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'swarmnet' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
