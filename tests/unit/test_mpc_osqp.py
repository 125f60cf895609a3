"""OSQP driven directly (``swarmnet.core.mpc_osqp``) is ``osqp.OSQP``, bit for bit.

The planners set up and solve OSQP through its extension without the package's Python layer
(which imports scipy.sparse and jinja2); the numbers must not change: the same CSC arrays, the
same settings and vectors, hence the same iterates and solutions, warm start included.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from probes import probe

from swarmnet.core import mpc_axis, mpc_osqp
from swarmnet.core.mpc_params import PRESETS, MpcParams


def _dense_cases() -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    sparse_ish = rng.normal(size=(9, 6))
    sparse_ish[rng.random((9, 6)) < 0.5] = 0.0
    sparse_ish[:, 2] = 0.0  # an empty column
    qp = mpc_axis._condensed(40, 0.2, (1.0, 0.5, 0.2, 0.005))
    dense = [np.zeros((3, 3)), np.triu(rng.normal(size=(5, 5))), sparse_ish]
    for m in (qp.hess_upper, qp.constraints):
        full = np.zeros(m.shape)
        for j in range(m.shape[1]):
            column = slice(m.indptr[j], m.indptr[j + 1])
            full[m.indices[column], j] = m.data[column]
        dense.append(full)
    return dense


@pytest.mark.parametrize("dense", _dense_cases(), ids=lambda d: f"{d.shape[0]}x{d.shape[1]}")
def test_csc_from_dense_is_scipys_csc_matrix(dense: np.ndarray) -> None:
    import scipy.sparse as sp

    ours, theirs = mpc_osqp.Csc.from_dense(dense), sp.csc_matrix(dense)
    assert ours.shape == theirs.shape and ours.nnz == theirs.nnz
    for a, b in ((ours.indptr, theirs.indptr), (ours.indices, theirs.indices)):
        assert a.dtype == np.int32 and np.array_equal(a, b)
    assert ours.data.dtype == np.float64 and ours.data.tobytes() == theirs.data.tobytes()


def _states(count: int, seed: int) -> list[tuple[tuple[float, float, float], float]]:
    """Start states and goals from rest to the limits: many leave the box (OSQP works)."""
    rng = np.random.default_rng(seed)
    return [
        ((float(rng.normal(0, 5)), float(rng.uniform(-4, 4)), float(rng.uniform(-2, 2))),
         float(rng.normal(0, 20)))
        for _ in range(count)
    ]  # fmt: skip


@pytest.mark.parametrize("weights", [None, (10.0, 1.0, 0.02, 0.002)], ids=["hold", "track"])
def test_the_direct_solver_is_osqp_OSQP_bit_for_bit(weights: tuple | None) -> None:
    """The same warm-started sequence of solves, one planner on each path: every solution
    and status equal bit for bit (ADMM only, the exact optimum off)."""
    import osqp

    lim = PRESETS["medium"][0]
    params = replace(MpcParams(), exact_when_free=False)
    direct = mpc_axis.AxisPlanner(params, lim, weights)
    package = mpc_axis.AxisPlanner(params, lim, weights)
    assert isinstance(direct._solver, mpc_osqp.BuiltinSolver)
    qp_ = mpc_axis._condensed(params.horizon_steps, params.step_s, direct._weights)
    n = params.horizon_steps
    box = np.concatenate([np.full(n, lim.v_max), np.full(n, lim.a_max)])
    lower, upper = package._bounds(np.zeros(3), box)
    package._solver = mpc_axis._PackageSolver(qp_, np.zeros(n), lower, upper, direct._settings)
    assert isinstance(package._solver._solver, osqp.OSQP)
    statuses = set()
    for x0, goal in _states(60, seed=3):
        a, b = direct.solve(x0, goal, box), package.solve(x0, goal, box)
        assert direct.last_status == package.last_status
        statuses.add(direct.last_status)
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            assert np.array(a).tobytes() == np.array(b).tobytes()
    assert "solved" in statuses


def test_the_usable_statuses_are_the_extension_s() -> None:
    ext = mpc_osqp.extension()
    assert ext is not None
    assert mpc_osqp.solved_statuses(ext) == mpc_axis._USABLE


def test_an_unknown_setting_is_refused() -> None:
    ext = mpc_osqp.extension()
    qp_ = mpc_axis._condensed(40, 0.2, (1.0, 0.5, 0.2, 0.005))
    with pytest.raises(ValueError, match="no_such"):
        mpc_osqp.BuiltinSolver(
            ext, qp_.hess_upper, np.zeros(40), qp_.constraints, np.full(120, -1.0),
            np.full(120, 1.0), {"no_such": 1},
        )  # fmt: skip


def test_setting_up_a_solver_imports_neither_scipy_nor_the_osqp_package() -> None:
    """The planners' solver in a fresh process: only the extension is loaded, and the
    stand-ins its CSC constructor was shown are gone afterwards."""
    code = (
        "import sys\n"
        "from dataclasses import replace\n"
        "from swarmnet.core.mpc_axis import AxisPlanner\n"
        "from swarmnet.core.mpc_params import AxisLimits, MpcParams\n"
        "p = AxisPlanner(replace(MpcParams(), exact_when_free=False), AxisLimits(2.0, 3.0, 5.0))\n"
        "import numpy as np\n"
        "plan = p.solve((0.0, 1.9, 0.5), 10.0, np.full(80, 2.0))\n"
        "names = [m for m in sys.modules if m.split('.')[0] in ('scipy', 'osqp', 'jinja2')]\n"
        "print(p.last_status, plan is not None, ' '.join(sorted(names)))\n"
    )
    assert probe(code).split() == ["solved", "True", "osqp.ext_builtin"]
