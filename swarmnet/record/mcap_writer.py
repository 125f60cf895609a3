"""mcap's ``Writer`` imported without ``importlib.metadata`` (~20-35 ms of a run's start-up).

``mcap.writer`` asks ``importlib.metadata.version("mcap")`` at import for its default library
string, and that import (with ``email``, ``zipfile``, ``socket`` under it) and the look-up were
~3 % of ``swarm sim --out``'s 1.0 s at 100 UAVs. The recorder passes its own library string,
so while ``mcap.writer`` is imported here ``importlib.metadata`` is a stand-in whose
``version`` says "not found"; the module's version and ``LIBRARY_IDENTIFIER`` are then set to
what the lookup gives (``mcap.__version__``, the same number) and the stand-in is removed, so
any later ``import importlib.metadata`` loads the real one. Once ``importlib.metadata`` is
loaded, or ``mcap.writer`` is, this is a plain import. ``swarmnet.record`` imports this
module first, before anything imports ``mcap.writer``.
"""

from __future__ import annotations

import sys
import types
from typing import Any


def _import_writer() -> Any:
    name = "importlib.metadata"
    if name in sys.modules or "mcap.writer" in sys.modules:
        import mcap.writer

        return mcap.writer

    class PackageNotFoundError(ModuleNotFoundError):
        """The stand-in's "not found" (``mcap.writer`` catches it)."""

    def version(distribution: str) -> str:
        raise PackageNotFoundError(distribution)

    stand_in: Any = types.ModuleType(name)
    stand_in.PackageNotFoundError, stand_in.version = PackageNotFoundError, version
    sys.modules[name] = stand_in
    try:
        import mcap
        import mcap.writer
    finally:
        if sys.modules.get(name) is stand_in:
            del sys.modules[name]
    module: Any = mcap.writer
    module.__version__ = mcap.__version__
    module.LIBRARY_IDENTIFIER = f"mcap-python/{mcap.__version__}"
    # ``start``'s default library string was bound at its definition: the same text again.
    module.Writer.start.__defaults__ = ("", module.LIBRARY_IDENTIFIER)
    return module


WRITER_MODULE: Any = _import_writer()
"""``mcap.writer``, imported."""
