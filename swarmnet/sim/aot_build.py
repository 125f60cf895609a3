"""Build the simulator's families ahead of time: ``python -m swarmnet.sim.aot_build``.

For each family of ``swarmnet.sim.aot.FAMILIES`` without a module for its current sources
(``aot.module_path``), compile its entry points with numba's ``pycc`` (their callees are the
family's JIT twins, ``compiled.twins``, compiled into the same module) for a generic x86-64
CPU, in a temporary directory renamed into place when done (two builds at once cannot leave
half a module). Needs numba and a C compiler (``pycc`` compiles its small C glue); without
them, or on any failure, it says so on one line and exits 0: ``swarm sim`` then uses numba's
JIT as before. ``scripts/_venv.sh`` runs it after installing (~0.1 s when up to date).
"""

from __future__ import annotations

import argparse
import importlib
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

from swarmnet.sim import aot


def numba_type(kind: str) -> Any:
    """The numba type of an ``aot.FAMILIES`` argument kind."""
    from numba import types

    scalars = {"int": types.int64, "float": types.float64, "bool": types.boolean}
    if kind in scalars:
        return scalars[kind]
    if "*" in kind:
        return types.UniTuple(types.float64, int(kind.split("*")[1]))
    code, _, shape = kind.partition(":")
    dtypes = {"f8": types.float64, "i8": types.int64, "i4": types.int32, "i1": types.int8,
              "u8": types.uint64, "u1": types.uint8, "b1": types.boolean}  # fmt: skip
    return types.Array(dtypes[code], int(shape[:-1]), shape[-1])  # type: ignore[call-overload]


def family_functions(family: str) -> tuple[Any, ...]:
    """The family's ``FAMILY`` (its module imported)."""
    return tuple(importlib.import_module(aot.FAMILIES[family][0]).FAMILY)


def stale() -> list[str]:
    """The families without a module built from their current sources."""
    return [f for f in aot.FAMILIES if not aot.module_path(f, family_functions(f)).is_file()]


def build(family: str) -> Path:
    """Compile ``family`` into its module; its path."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending deprecation
        from numba.pycc import CC

    from swarmnet.sim import compiled

    functions = family_functions(family)
    target = aot.module_path(family, functions)
    twins = compiled.twins(functions, cache=False)
    if twins is None:
        raise RuntimeError("numba is off (SWARMNET_JIT=0) or not installed")
    target.parent.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent.parent) as tmp:
        cc = CC(aot.module_name(family))
        cc.output_dir = tmp
        cc.target_cpu = ""  # generic x86-64: no FMA instruction, whatever the build host
        for name, kinds in aot.FAMILIES[family][1].items():
            # Argument types only: numba infers the return type, as the JIT does.
            function: Any = twins[name]  # a numba dispatcher: its py_func the re-bound copy
            cc.export(name, tuple(numba_type(k) for k in kinds))(function.py_func)
        cc.compile()
        built = Path(tmp) / target.name
        staging = Path(tmp) / "done"
        staging.mkdir()
        shutil.move(str(built), staging / target.name)
        try:
            staging.rename(target.parent)
        except OSError:
            if not target.is_file():  # not another build's, just finished
                raise
    return target


def main(argv: list[str] | None = None) -> int:
    """Build every stale family; 0 whatever happens (a failure leaves numba's JIT path)."""
    parser = argparse.ArgumentParser(
        description="Compile swarm sim's kernels ahead of time (numba pycc), once per source."
    )
    parser.parse_args(argv)  # --help only; nothing is said when every module is up to date
    if not aot.allowed():
        return 0
    try:
        todo = stale()
    except Exception as exc:  # numba or a family missing: the JIT path stays
        print(f"swarmnet: kernels not compiled ahead of time ({exc}); numba's JIT is used",
              file=sys.stderr)  # fmt: skip
        return 0
    if not todo:
        return 0
    print(f"swarmnet: compiling swarm sim's kernels ahead of time ({', '.join(todo)}; once, "
          f"~1-3 min)", file=sys.stderr, flush=True)  # fmt: skip
    start = time.perf_counter()
    for family in todo:
        try:
            build(family)
        except Exception as exc:  # no compiler, an unsupported feature: the JIT path stays
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            print(f"swarmnet: family {family} not compiled ahead of time ({first}); "
                  f"numba's JIT is used for it", file=sys.stderr)  # fmt: skip
    print(f"swarmnet: kernels compiled ahead of time in {time.perf_counter() - start:.0f} s",
          file=sys.stderr)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
