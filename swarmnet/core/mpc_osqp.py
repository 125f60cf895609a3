"""OSQP's built-in solver driven directly, without the ``osqp`` package's Python layer.

``osqp.OSQP`` (osqp-python 1.x) is a thin wrapper over its extension module
``osqp.ext_builtin``, but importing the package imports scipy.sparse and jinja2 (for code
generation) first: ~50 ms of a multirotor ``swarm sim``'s start-up, nearly what a 10 s run's
313 solves take. The planners' matrices are small dense arrays, so this module loads the
extension alone and makes the calls ``osqp.OSQP.setup``, ``update`` and ``solve`` make, with
the same data in the same order: the same iterates, bit for bit
(``tests/unit/test_mpc_osqp.py`` holds it against ``osqp.OSQP`` on the planners' QPs).

The extension's ``CSC`` constructor imports scipy.sparse itself, only to ask
``isspmatrix_csc`` of its argument (osqp-python's ``src/bindings.cpp.in``) and otherwise reads
``shape``, ``indptr``, ``indices``, ``data`` and ``nnz``. Unless scipy.sparse is loaded anyway,
``csc()`` answers that question with a stand-in held in ``sys.modules`` (with one for the
top-level ``scipy`` that a dotted import from C loads too) for the duration of that one
constructor call, on the calling thread; nothing else of scipy is asked for.

If the extension cannot be loaded that way (another osqp layout), ``osqp.OSQP`` itself is used:
slower to import, the same numbers.
"""

from __future__ import annotations

import functools
import importlib.machinery
import importlib.util
import sys
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

EXTENSION = "osqp.ext_builtin"
"""The built-in algebra's extension module (what ``osqp.OSQP(algebra="builtin")`` uses)."""


@functools.cache
def extension() -> ModuleType | None:
    """``osqp.ext_builtin``, loaded without running the ``osqp`` package (None if it cannot be).

    It goes into ``sys.modules`` under its own name, so a later ``import osqp`` (a test, the
    reference check) finds this very module and both share its types."""
    loaded = sys.modules.get(EXTENSION)
    if loaded is not None:
        return loaded
    spec = importlib.util.find_spec("osqp")  # finds the package without importing it
    if spec is None or not spec.submodule_search_locations:
        return None
    found = importlib.machinery.PathFinder.find_spec(
        "ext_builtin", list(spec.submodule_search_locations)
    )
    if found is None or not isinstance(found.loader, importlib.machinery.ExtensionFileLoader):
        return None
    ext_spec = importlib.util.spec_from_file_location(
        EXTENSION,
        found.origin,
        loader=importlib.machinery.ExtensionFileLoader(EXTENSION, str(found.origin)),
    )
    if ext_spec is None or ext_spec.loader is None:
        return None
    module = importlib.util.module_from_spec(ext_spec)
    ext_spec.loader.exec_module(module)
    if not _usable_extension(module):
        return None
    sys.modules[EXTENSION] = module
    return module


def _usable_extension(module: ModuleType) -> bool:
    """The calls below exist and take double precision and 32-bit indices (as built)."""
    names = ("CSC", "OSQPSettings", "OSQPSolver", "osqp_set_default_settings", "OSQP_INFTY")
    return (
        all(hasattr(module, n) for n in names)
        and getattr(module, "OSQP_USE_FLOAT", 1) == 0
        and getattr(module, "OSQP_USE_LONG", 1) == 0
    )


@dataclass(frozen=True, eq=False)
class Csc:
    """A compressed-sparse-column matrix as the extension's ``CSC`` reads it (the attributes
    of a ``scipy.sparse.csc_matrix``)."""

    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray

    @property
    def nnz(self) -> int:
        """The number of stored entries."""
        return int(self.data.size)

    @classmethod
    def from_dense(cls, dense: np.ndarray) -> Csc:
        """``scipy.sparse.csc_matrix(dense)``: the non-zero entries column by column, rows
        ascending within a column, int32 indices."""
        by_column = np.ascontiguousarray(dense.T)
        columns, rows = np.nonzero(by_column)
        counts = np.bincount(columns, minlength=dense.shape[1])
        indptr = np.zeros(dense.shape[1] + 1, np.int32)
        np.cumsum(counts, out=indptr[1:])
        return cls(
            (int(dense.shape[0]), int(dense.shape[1])),
            indptr,
            rows.astype(np.int32),
            np.ascontiguousarray(by_column[columns, rows], np.float64),
        )


class _SparseStandIn(ModuleType):
    """What ``CSC(A)`` asks of scipy.sparse: whether ``A`` is already compressed columns."""

    @staticmethod
    def isspmatrix_csc(matrix: object) -> bool:
        return isinstance(matrix, Csc)

    @staticmethod
    def csc_matrix(matrix: object) -> object:
        raise TypeError(f"not a Csc: {type(matrix).__name__}")


def csc(ext: ModuleType, matrix: Csc) -> Any:
    """The extension's ``CSC`` of ``matrix`` (the arrays are read, not converted)."""
    real = sys.modules.get("scipy.sparse")
    if real is not None and not isinstance(real, _SparseStandIn):
        return ext.CSC(real.csc_matrix((matrix.data, matrix.indices, matrix.indptr),
                                       shape=matrix.shape))  # fmt: skip
    # Importing "scipy.sparse" from C also imports (and returns) the top-level "scipy".
    stand_ins: dict[str, ModuleType] = {"scipy.sparse": _SparseStandIn("scipy.sparse")}
    if "scipy" not in sys.modules:
        stand_ins["scipy"] = ModuleType("scipy")
    sys.modules.update(stand_ins)
    try:
        return ext.CSC(matrix)
    finally:
        for name, module in stand_ins.items():
            if sys.modules.get(name) is module:
                del sys.modules[name]


class BuiltinSolver:
    """One OSQP problem with a constant P (upper triangle) and A: ``setup``, then ``update``
    of q, l, u and ``solve``, as ``osqp.OSQP(algebra="builtin")`` makes them."""

    def __init__(
        self,
        ext: ModuleType,
        hess_upper: Csc,
        q: np.ndarray,
        constraints: Csc,
        lower: np.ndarray,
        upper: np.ndarray,
        settings: dict[str, Any],
    ) -> None:
        self._ext = ext
        self._infinity = float(ext.OSQP_INFTY)
        m, n = constraints.shape
        config = ext.OSQPSettings()
        ext.osqp_set_default_settings(config)
        for key, value in settings.items():
            if key.startswith("_") or not hasattr(config, key):
                raise ValueError(f"OSQP setting: unknown {key!r}")
            setattr(config, key, value)
        try:
            self._solver = ext.OSQPSolver(
                csc(ext, hess_upper), np.asarray(q, np.float64), csc(ext, constraints),
                np.maximum(lower, -self._infinity), np.minimum(upper, self._infinity),
                m, n, config,
            )  # fmt: skip
        except ValueError as error:  # what osqp.OSQP raises as OSQPException
            raise RuntimeError(f"OSQP setup failed: {error}") from None

    def update(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
        """The next solve's linear term and bounds (clipped to OSQP's infinity, as
        ``osqp.OSQP.update`` does)."""
        self._solver.update_data_vec(
            q=q, l=np.maximum(lower, -self._infinity), u=np.minimum(upper, self._infinity)
        )

    def solve(self) -> tuple[int, str, np.ndarray]:
        """(OSQP's status value, its name, the primal solution)."""
        solver = self._solver
        solver.solve()
        info = solver.info
        return int(info.status_val), str(info.status), solver.solution.x


def solved_statuses(ext: ModuleType) -> tuple[int, int]:
    """The status values of a usable solution: solved, and solved inaccurately."""
    status = ext.osqp_status_type
    return (int(status.OSQP_SOLVED.value), int(status.OSQP_SOLVED_INACCURATE.value))
