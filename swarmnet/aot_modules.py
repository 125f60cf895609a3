"""Extension modules built ahead of time: where they are kept, their keys, and loading one.

What both runners need of ``swarmnet.sim.aot`` (which builds and guards the simulator's
families): ``swarm sim`` loads its families through it, and a UAV process loads the flock
family's module for its own step (``swarmnet.runtime.uav_kernel``) without importing
``swarmnet.sim`` (which imports the recorder and mcap). Nothing here imports numba.

A module lives under ``aot_dir() / f"{family}-{key}"``, ``key`` a digest of the family's
source files (those of its functions, of ``swarmnet.sim.aot``, its builder and this module)
and of the numba, numpy and Python versions, so a module built from other sources is never
found.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Iterable
from pathlib import Path
from types import ModuleType

import numpy as np


def mode() -> str:
    """``SWARMNET_JIT``: ``"0"`` nothing compiled, ``"jit"`` numba's JIT twins on every
    run, else ahead of time when built (``""`` unset, ``"1"`` every run compiled)."""
    return os.environ.get("SWARMNET_JIT", "").strip().lower()


def allowed() -> bool:
    """Whether ``SWARMNET_JIT`` lets a run take the families built ahead of time."""
    return mode() not in ("0", "jit")


def cache_path(variable: str, leaf: str) -> Path:
    """``$variable`` if set, else ``swarmnet/<leaf>`` in the user's cache folder
    (``$XDG_CACHE_HOME`` or ``~/.cache``): where compiled code is kept."""
    env = os.environ.get(variable)
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "swarmnet" / leaf


def aot_dir() -> Path:
    """Where the built modules are kept (``$SWARMNET_AOT_DIR``, default beside numba's
    cache: ``~/.cache/swarmnet/aot``)."""
    return cache_path("SWARMNET_AOT_DIR", "aot")


def numba_version() -> str:
    """The installed numba's version from its ``dist-info`` directory's name, without
    importing it (``importlib.metadata.version`` costs ~50 ms); ``""`` if not found."""
    spec = importlib.util.find_spec("numba")
    if spec is None or spec.origin is None:
        return ""
    site = Path(spec.origin).parent.parent
    names = [p.name for p in site.glob("numba-*.dist-info")]
    return names[0][len("numba-") : -len(".dist-info")] if len(names) == 1 else ""


def loader_files() -> set[str]:
    """The files every family's key covers besides its functions': the builder's, the
    guards' and this loader's."""
    here = Path(__file__).resolve()
    sim = here.parent / "sim"
    return {str(here), str(sim / "aot.py"), str(sim / "aot_build.py")}


def key_of(files: Iterable[str]) -> str:
    """A digest of ``files`` (with :func:`loader_files`) and the numba, numpy and Python
    versions (and this platform's extension suffix)."""
    digest = hashlib.sha256()
    for part in (numba_version(), np.__version__, sys.version, suffix()):
        digest.update(part.encode() + b"\0")
    for path in sorted(set(files) | loader_files()):
        digest.update(Path(path).name.encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()[:16]


def suffix() -> str:
    """This platform's extension module suffix."""
    return importlib.machinery.EXTENSION_SUFFIXES[0]


def module_name(family: str) -> str:
    """The extension module's name for ``family``."""
    return f"swarmnet_aot_{family}"


def module_path_of(family: str, files: Iterable[str]) -> Path:
    """Where ``family``'s module built from the current ``files`` is (or would be)."""
    return aot_dir() / f"{family}-{key_of(files)}" / (module_name(family) + suffix())


def load_module(family: str, path: Path) -> ModuleType | None:
    """The extension module at ``path``, or None if it is not there or fails to load."""
    if not path.is_file():
        return None
    try:
        spec = importlib.util.spec_from_file_location(module_name(family), path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except (ImportError, OSError, AssertionError):
        return None
    return module
