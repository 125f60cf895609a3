"""The recorder's compiled twins (``swarmnet.record.text_compiled``) for a compiled run.

The recorder sits a layer below the simulator and compiles nothing itself; the simulator, once
its own kernels are compiled (``flock_compiled.worth_compiling``), hands the recorder its
family compiled the same way (``compiled.twins_once``: built ahead of time, else numba's
cache; no fastmath), and nothing without numba or with ``SWARMNET_JIT=0``.
"""

from __future__ import annotations

from swarmnet.record import text_compiled
from swarmnet.sim import compiled


def install() -> bool:
    """Give the recorder its compiled twins; whether it has them (False: compiling off)."""
    twins = compiled.twins_once(text_compiled.FAMILY)
    if twins is None:
        return False
    text_compiled.install(twins)
    return True
