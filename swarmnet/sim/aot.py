"""The simulator's compiled families built ahead of time: loaded with numpy only, no numba.

``swarm sim`` runs its kernels compiled (``swarmnet.sim.compiled``); numba's JIT makes them
at run time, and its import and registries cost a run ~0.27 s before the first loop, more
than a short run's whole loop. ``python -m swarmnet.sim.aot_build`` (``scripts/_venv.sh``
runs it after installing) compiles each family of :data:`FAMILIES` once with numba's
``pycc`` into an extension module for the exact argument types the simulator passes
(:data:`FAMILIES`' signatures, those numba's JIT sees on every world), for a generic x86-64
CPU (no FMA instructions exist there, so no contraction can change a rounding; no fastmath,
as the JIT twins). :func:`load` hands the family's functions to ``compiled.twins_once``
instead of numba's twins when a module built from the current sources is there.

Staleness: a module lives under a key (:func:`key`) of the family's source files, this
file's, the builder's and the loader's (``swarmnet.aot_modules``, which a UAV process uses
too, without importing ``swarmnet.sim``), and the numba, numpy and Python versions; a run
with any of them changed finds no module under its key and takes numba's JIT path as before.
``SWARMNET_JIT=0`` (nothing compiled) and ``SWARMNET_JIT=jit`` (numba's JIT only) skip this
module.

Types: an extension module built by ``pycc`` checks only an array argument's item size (an
int64 array passed for a float64 one is read as floats; an array of more dimensions than
declared overruns its struct). Each function :func:`load` returns is therefore guarded: it
checks every argument against its declared type (array dtype, dimensions, C order; exact
scalar types; tuples of floats) and calls the compiled function only if all match, else the
interpreted function (the same bits, slowly) and counts it in :data:`MISMATCHES`, which the
tests hold at zero on every world.
"""

from __future__ import annotations

import inspect
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swarmnet.aot_modules import (
    allowed,
    aot_dir,
    cache_path,
    key_of,
    load_module,
    mode,
    module_name,
    module_path_of,
    numba_version,
)

__all__ = [
    "FAMILIES", "MISMATCHES", "aot_dir", "allowed", "available", "cache_path", "family_of",
    "forget", "guarded", "key", "load", "mode", "module_name", "module_path", "numba_version",
]  # fmt: skip

# Argument types, one string each: "f8:2C" is a C-ordered 2-d float64 array ("A": any
# order), "int", "float" and "bool" scalars (Python's or numpy's), "f8*25" a tuple of 25
# floats. Each family: the module that holds its FAMILY and its entry points' arguments.
FAMILIES: dict[str, tuple[str, dict[str, tuple[str, ...]]]] = {
    "flock": (
        "swarmnet.sim.flock_compiled",
        {
            "step_fleet": (
                "f8:2C", "f8:2C", "i8:1C", "i8:1C", "f8:1C", "f8:1C", "b1:1C",
                "i8:1C", "i8:1C", "f8:1C", "f8:1C", "f8:1C",
                "i8:1C", "i8:1C", "i8:1C", "i8:1C",
                "bool", "float", "float", "float", "f8*25", "f8:2C",
                "i8:1C", "i8:1C", "i8:1C",
            ),
            "select_pairs": (
                "f8:2C", "f8:2C", "i8:2C", "int", "int", "int", "int", "float",
                "f8:2C", "f8:2C", "f8:1C", "bool", "float", "float", "float", "f8*25",
                "i8:1C", "i8:1C",
            ),
            "rank_hits": (
                "i8:1C", "i8:1C", "f8:1C", "f8:2C", "float", "i8:1C", "i8:1C", "f8:1C",
                "f8:2C",
            ),
        },
    ),
    "record": (
        "swarmnet.record.text_compiled",
        {
            "split_links": ("i8:1C", "int"),
            "table_text": ("i8:1C", "u1:2C", "i8:1C", "bool"),
            "directed_keys": ("i8:1C", "i8:1C", "i8:1C", "i8:1C"),
            "contains_dense": ("i8:1C", "i8:1C", "int"),
        },
    ),
    "radio": (
        "swarmnet.sim.radio_kernel",
        {
            "decide_round": (
                "i8:1C", "i8:1C", "f8:2C", "float", "i8:1C", "int", "i8:1C", "i1:1C",
                "f8:1C", "u8:1C", "float", "float", "bool", "float", "float", "float",
                "float", "float", "int", "float", "float", "float", "float", "float",
                "float", "float", "bool", "float", "float", "bool",
                "i8:1C", "i8:1C", "f8:1C", "f8:1C", "i8:1C",
            ),
            "gather_deliveries": (
                "i8:1A", "i8:1A", "i8:1C", "f8:2C", "f8:2C", "f8:1C", "i8:1C", "i8:1C",
                "f8:2C", "f8:2C", "f8:1C",
            ),
        },
    ),
    "table": (
        "swarmnet.sim.table_kernel",
        {
            "hear_merge": (
                "i8:1C", "f8:1C", "i8:1C", "f8:2C", "f8:2C", "f8:1C", "f8:1C", "i8:1C",
                "i8:1C", "f8:1C", "i8:1C", "f8:2C", "f8:2C", "f8:1C", "float", "float",
                "float", "float", "float", "int", "i8:1C", "f8:1C", "i8:1C", "f8:2C",
                "f8:2C", "f8:1C", "f8:1C", "i8:1C", "b1:1C", "i8:1C", "i8:1C", "bool",
                "i8:1C", "i8:1C",
            ),
            "neighbours_pass": (
                "i8:1C", "f8:2C", "f8:2C", "f8:1C", "f8:1C", "int", "f8:2C", "f8:1C",
                "float", "float", "float", "bool", "i4:1C", "f8:1C", "f8:1C", "int",
                "float", "float", "float", "i8:1C", "i8:1C", "f8:2C", "f8:2C", "b1:1C",
            ),
        },
    ),
    "flight": (
        "swarmnet.sim.flight_compiled",
        {
            "fly_fleet": (
                "int", "f8:2C", "f8:2C", "f8:2C", "f8:2C", "f8:1C", "f8:2C", "f8:2C",
                "f8:3C", "i8:1C", "f8*20", "f8*34", "f8*18",
            ),
        },
    ),
}  # fmt: skip
"""Each family's module (its ``FAMILY``) and its entry points' argument types: those numba's
JIT compiles on the worlds (``tests/unit/test_sim_aot.py`` checks that they are all)."""

MISMATCHES: dict[str, int] = {}
"""Calls by entry point that did not match the declared types (run interpreted)."""

_LOADED: dict[str, dict[str, Callable[..., Any]] | None] = {}
_PATHS: dict[str, Path] = {}


def key(functions: Sequence[Callable[..., Any]]) -> str:
    """A digest of the family's source files, this module's, the builder's, the loader's
    (``swarmnet.aot_modules``) and the numba, numpy and Python versions (and this platform's
    extension suffix)."""
    return key_of(inspect.getfile(f) for f in functions)


def module_path(family: str, functions: Sequence[Callable[..., Any]]) -> Path:
    """Where ``family``'s module built from the current sources is (or would be); the key
    found once per process (:func:`forget` finds it again)."""
    where = _PATHS.get(family)
    if where is None:
        where = module_path_of(family, (inspect.getfile(f) for f in functions))
        _PATHS[family] = where
    return where


def family_of(functions: Sequence[Callable[..., Any]]) -> str | None:
    """The name in :data:`FAMILIES` of this family (its module's ``FAMILY``), or None."""
    wanted = tuple(functions)
    for name, (module, _entries) in FAMILIES.items():
        held = sys.modules.get(module)
        if held is not None and tuple(getattr(held, "FAMILY", ())) == wanted:
            return name
    return None


def available(functions: Sequence[Callable[..., Any]]) -> bool:
    """Whether ``functions`` (a family's ``FAMILY``) has a built module for its current
    sources and ``SWARMNET_JIT`` allows it (no import)."""
    if not allowed():
        return False
    family = family_of(functions)
    return family is not None and (
        _LOADED.get(family) is not None or module_path(family, functions).is_file()
    )


def load(functions: Sequence[Callable[..., Any]]) -> dict[str, Callable[..., Any]] | None:
    """The family's entry points compiled ahead of time and guarded, by name, or None (no
    module for the current sources, ``SWARMNET_JIT`` says otherwise, or it fails to load)."""
    if not allowed():
        return None
    family = family_of(functions)
    if family is None:
        return None
    if family in _LOADED:
        return _LOADED[family]
    module = load_module(family, module_path(family, functions))
    made: dict[str, Callable[..., Any]] | None = None
    if module is not None:
        interpreted = {f.__name__: f for f in functions}
        try:
            made = {
                name: guarded(name, getattr(module, name), interpreted[name], kinds)
                for name, kinds in FAMILIES[family][1].items()
            }
        except AttributeError:
            made = None  # numba's JIT instead
    _LOADED[family] = made
    return made


_DTYPES = {
    code: np.dtype(code) for code in ("f8", "i8", "i4", "i1", "u8", "u1", "b1")
}  # fmt: skip


def _check(i: int, kind: str, names: dict[str, Any]) -> str:
    """The Python condition that argument ``a{i}`` has type ``kind`` (names it uses go
    into ``names``)."""
    a = f"a{i}"
    if kind == "int":
        return f"type({a}) in _INT"
    if kind == "float":
        return f"type({a}) in _FLOAT"
    if kind == "bool":
        return f"type({a}) in _BOOL"
    if "*" in kind:
        length = int(kind.split("*")[1])
        names[f"_last{i}"] = [None]
        return (
            f"({a} is _last{i}[0] or (type({a}) is tuple and len({a}) == {length} and "
            f"all(type(v) in _FLOAT for v in {a}) and _remember(_last{i}, {a})))"
        )
    code, _, shape = kind.partition(":")
    ndim, order = int(shape[:-1]), shape[-1]
    names[f"_d{i}"] = _DTYPES[code]
    # ``is`` first, ``==`` for the equal descriptors numpy also makes (C long and long long
    # are both int64 here; numba types both as int64).
    dtype = f"({a}.dtype is _d{i} or {a}.dtype == _d{i})"
    test = f"type({a}) is _nd and {dtype} and {a}.ndim == {ndim}"
    return test + (f" and {a}.flags.c_contiguous" if order == "C" else "")


def _remember(box: list[Any], value: Any) -> bool:
    box[0] = value
    return True


def guarded(
    name: str, fast: Callable[..., Any], slow: Callable[..., Any], kinds: Sequence[str]
) -> Callable[..., Any]:
    """``fast`` (the compiled ``name``) when every argument is of its kind in ``kinds``,
    else ``slow`` (the interpreted function), counted in :data:`MISMATCHES`."""
    names: dict[str, Any] = {
        "_fast": fast, "_slow": slow, "_nd": np.ndarray, "_INT": (int, np.int64),
        "_FLOAT": (float, np.float64), "_BOOL": (bool, np.bool_), "_remember": _remember,
        "_miss": _miss, "_name": name,
    }  # fmt: skip
    args = ", ".join(f"a{i}" for i in range(len(kinds)))
    test = " and ".join(_check(i, kind, names) for i, kind in enumerate(kinds))
    source = (
        f"def {name}({args}):\n"
        f"    if {test}:\n"
        f"        return _fast({args})\n"
        f"    _miss(_name)\n"
        f"    return _slow({args})\n"
    )
    exec(compile(source, f"<aot guard {name}>", "exec"), names)  # generated: one check a kind
    function: Callable[..., Any] = names[name]
    function.__doc__ = f"``{name}`` compiled ahead of time, its arguments' types checked."
    return function


def _miss(name: str) -> None:
    MISMATCHES[name] = MISMATCHES.get(name, 0) + 1


def forget() -> None:
    """Drop what :func:`load` has loaded and the keys found (tests: the next load looks
    again)."""
    _LOADED.clear()
    _PATHS.clear()
