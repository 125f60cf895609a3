"""Compiled twins of pure functions: the same source run by numba, for the simulator only.

``twins(functions)`` hands each function's own code to ``numba.njit`` (no ``fastmath``, so
no reassociation and no fused multiply-add: every operation rounds as in Python), with its
globals re-bound so that a function of the family calls the others' compiled twins. The
functions stay as they are for everybody else: a UAV process never imports numba and runs
them interpreted. Rules for a family: call each other by bare module-level names (``from m
import f``, not ``m.f``), use numbers, tuples and numpy arrays only, pass no constant that
LLVM could fold into a rounding Python does not make (see ``swarmnet.core.flight_kernel`` on
``x ** 2``), and test the twins bit for bit against the interpreted functions.

Compiled code is cached on disk (``$SWARMNET_JIT_CACHE``, default ``~/.cache/swarmnet/jit``)
under a key made of the family's source files and numba's version, so an edit to any file of
the family (not only the caller's, which is all numba itself checks) compiles afresh; the
first run of a family costs seconds (:func:`compile_seconds` says how many), later runs load
it in a fraction of one. ``SWARMNET_JIT=0``, or numba not installed, turns compiling off:
``twins`` returns None and the caller keeps the interpreted functions. A family built ahead
of time for its current sources (``swarmnet.sim.aot``; ``scripts/_venv.sh`` builds them) is
what :func:`twins_once` returns instead of numba's twins, with no numba imported;
``SWARMNET_JIT=jit`` asks for numba's JIT twins even so (and, as ``1``, on every run).
``SWARMNET_JIT=1`` (:func:`forced`) compiles every run; unset, a caller may leave a run too
short to repay numba's loading interpreted (``flock_compiled.worth_compiling``).
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import inspect
import os
import sys
import time
import types
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from swarmnet.sim import aot

_COMPILE_SECONDS: dict[str, float] = {}

UNUSED_BY_FAMILIES = ("scipy", "cffi")
"""Packages numba imports when it first compiles or loads anything, for features no family
uses: BLAS through ``scipy.linalg`` (``np.dot``, ``np.linalg``) and cffi functions. A
``swarm sim`` that needs neither (scipy only past 256 UAVs) paid them: forest9_3d, CPU
seconds, ``import numba`` 0.14, its registries 0.33 with them and 0.13 without, the six
cached kernels 0.02. :func:`numba_ready` hides them while numba loads, as if not installed
(numba then leaves BLAS and cffi out: a family that used them would fail to compile in its
tests, not change a float)."""
NUMBA_CONFIG_FILE = ".numba_config.yaml"
"""The working directory's numba config file, the one thing numba parses YAML for: without it
:func:`numba_ready` hides ``yaml`` too."""
_MADE: dict[tuple[Callable[..., Any], ...], dict[str, Callable[..., Any]]] = {}


def enabled() -> bool:
    """Whether compiling is on: numba importable and ``SWARMNET_JIT`` not ``0``."""
    return aot.mode() != "0" and _numba_installed()


@functools.cache
def _numba_installed() -> bool:
    # Looked up once: ``find_spec`` searches sys.path each time while numba is not imported
    # (a run with the families built ahead of time never imports it).
    return importlib.util.find_spec("numba") is not None


def forced() -> bool:
    """Whether ``SWARMNET_JIT=1`` (or ``jit``: numba's twins, not those built ahead of
    time) asks for compiled code on every run, however short."""
    return enabled() and aot.mode() in ("1", "jit")


def cache_dir() -> Path:
    """Where compiled families are kept (``$SWARMNET_JIT_CACHE``, default
    ``~/.cache/swarmnet/jit``)."""
    return aot.cache_path("SWARMNET_JIT_CACHE", "jit")


def family_key(functions: Sequence[Callable[..., Any]], version: str) -> str:
    """A digest of the source files that hold ``functions`` and of numba's ``version``."""
    digest = hashlib.sha256(version.encode())
    for path in sorted({inspect.getfile(f) for f in functions}):
        digest.update(path.encode())
        digest.update(Path(path).read_bytes())
    return digest.hexdigest()[:16]


def is_cached(functions: Sequence[Callable[..., Any]], entry: str) -> bool:
    """Whether the family's ``entry`` function has compiled code in the cache, or the
    family is built ahead of time (no numba import: a caller can say beforehand that a
    first run compiles)."""
    if not enabled():
        return False
    if aot.available(functions):
        return True
    from importlib.metadata import version

    key = family_key(functions, version("numba"))
    return any((cache_dir() / key).glob(f"**/*.{entry}-*.nbi"))


def numba_ready() -> None:
    """Import numba and load its compiler's registries (what its first compile or cache load
    would do) without the packages of :data:`UNUSED_BY_FAMILIES` that are not imported yet;
    they stay importable afterwards."""
    if _READY:
        return
    hidden = [name for name in UNUSED_BY_FAMILIES if name not in sys.modules]
    if "yaml" not in sys.modules and not os.path.isfile(NUMBA_CONFIG_FILE):
        # numba reads YAML only for a config file in the working directory (~5 ms of import).
        hidden.append("yaml")
    for name in hidden:
        sys.modules[name] = None  # type: ignore[assignment]  # ImportError while numba loads
    try:
        from numba.core.registry import cpu_target

        cpu_target.target_context.refresh()
    finally:
        for name in hidden:
            if name in sys.modules and sys.modules[name] is None:
                del sys.modules[name]
    _READY.append(True)


_READY: list[bool] = []


def twins(
    functions: Sequence[Callable[..., Any]], *, cache: bool = True
) -> dict[str, Callable[..., Any]] | None:
    """Compiled twins of ``functions`` by name, or None when compiling is off.

    Nothing compiles here: each twin compiles (or loads from the cache) on its first call,
    for the argument types of that call; :func:`warm` makes that happen at a chosen time.
    """
    if not enabled():
        return None
    numba_ready()
    import numba
    from numba.core import config

    originals: dict[str, types.FunctionType] = {}
    for f in functions:
        if not isinstance(f, types.FunctionType):
            raise TypeError(f"functions: {f!r} is not a plain Python function")
        originals[f.__name__] = f
    if len(originals) != len(functions):
        raise ValueError("functions: names must be distinct")
    previous = config.CACHE_DIR  # type: ignore[attr-defined]
    if cache:
        # Read once per function, when numba sets up its cache below.
        config.CACHE_DIR = str(  # type: ignore[attr-defined]
            cache_dir() / family_key(functions, numba.__version__)
        )
    try:
        compiled: dict[str, Callable[..., Any]] = {}
        namespaces = []
        for name, fn in originals.items():
            namespace = dict(fn.__globals__)
            namespaces.append(namespace)
            copy = types.FunctionType(fn.__code__, namespace, name, fn.__defaults__, fn.__closure__)
            copy.__qualname__, copy.__module__ = fn.__qualname__, fn.__module__
            compiled[name] = numba.njit(cache=cache)(copy)
    finally:
        config.CACHE_DIR = previous  # type: ignore[attr-defined]
    for namespace in namespaces:
        for name, fn in originals.items():
            if namespace.get(name) is fn:
                namespace[name] = compiled[name]
    return compiled


def twins_once(functions: Sequence[Callable[..., Any]]) -> dict[str, Callable[..., Any]] | None:
    """:func:`twins` of ``functions`` made once per process and kept (a family compiles or
    loads once), or None when compiling is off."""
    if not enabled():
        return None
    family = tuple(functions)
    made = _MADE.get(family)
    if made is None:
        # Built ahead of time for these sources (swarmnet.sim.aot): no numba to load.
        made = aot.load(family) or twins(family)
        if made is None:
            return None
        _MADE[family] = made
    return made


def made(functions: Sequence[Callable[..., Any]]) -> bool:
    """Whether :func:`twins_once` has made this family in this process."""
    return tuple(functions) in _MADE


def warm(label: str, call: Callable[[], object]) -> float:
    """Run ``call`` (a first call of compiled twins, which compiles or loads them) and
    remember its wall seconds under ``label``; returns them."""
    start = time.perf_counter()
    call()
    seconds = time.perf_counter() - start
    _COMPILE_SECONDS[label] = _COMPILE_SECONDS.get(label, 0.0) + seconds
    return seconds


def compile_seconds() -> dict[str, float]:
    """Seconds spent compiling or loading each warmed family in this process."""
    return dict(_COMPILE_SECONDS)
