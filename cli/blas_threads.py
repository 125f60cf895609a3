"""numpy loaded with one OpenBLAS thread for a command that computes on one core.

numpy's OpenBLAS starts a pool of threads, one per core, when numpy is imported, and
``import numpy`` took 50-60 ms longer for it here, wall and CPU (12 alternated processes
each way, 08:38 UTC, load 4: median 0.220 against 0.157 s wall, 0.178 against 0.127 s CPU).
``swarm sim`` needs none of them: it runs on one core (the benchmarks' figures are one core's),
and its matrix products are small (``order``'s (N, 3) by (3, N) cosines, the MPC's gemv).
Their bits do not depend on the thread count: (N, 3) by (3, N) products of N = 9 to 5000
gave the same bytes with 1 and 2 threads, and forest9_3d's runs (kinematic, multirotor, 100
UAVs) the same ``metrics.json`` and ``run.mcap``.

A thread count the user set (``OPENBLAS_NUM_THREADS``, ``GOTO_NUM_THREADS``,
``OMP_NUM_THREADS``: OpenBLAS reads them in that order) is left alone, and the variable is
removed again once numpy is loaded, so processes this one starts get the environment it got.
"""

from __future__ import annotations

import os
import sys

_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def import_numpy_on_one_thread() -> None:
    """Import numpy (if not yet imported) with OpenBLAS limited to one thread."""
    if "numpy" in sys.modules or any(os.environ.get(v) for v in _THREAD_VARIABLES):
        return
    os.environ["OPENBLAS_NUM_THREADS"] = "1"  # read once, when OpenBLAS is loaded
    try:
        import numpy  # noqa: F401
    finally:
        del os.environ["OPENBLAS_NUM_THREADS"]
