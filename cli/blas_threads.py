"""numpy loaded with one OpenBLAS thread for the commands that compute on one core.

numpy's OpenBLAS starts a pool of threads, one per core, when numpy is imported, and
``import numpy`` took 50-60 ms longer for it here, wall and CPU (12 alternated processes
each way, 08:38 UTC, load 4: median 0.220 against 0.157 s wall, 0.178 against 0.127 s CPU).
``swarm sim`` needs none of them: it runs on one core (the benchmarks' figures are one core's),
and its matrix products are small (``order``'s (N, 3) by (3, N) cosines, the MPC's gemv).
Their bits do not depend on the thread count: (N, 3) by (3, N) products of N = 9 to 5000
gave the same bytes with 1 and 2 threads, and forest9_3d's runs (kinematic, multirotor, 100
UAVs) the same ``metrics.json`` and ``run.mcap``.

The processes of ``swarm run`` (``swarm uav``, ``radio``, ``record``, ``clock`` and the
launcher: ``cli.main.RUNTIME_PROCESS_COMMANDS``) load numpy so too: N UAVs are N pools
starting on 2 cores while the run launches. Their loops never hand work to the pool (uprobes
on OpenBLAS's ``exec_blas``, 5 s and 8 s of 5-UAV nav_3d_5 runs: 0 calls; kinematic UAVs
made no BLAS call, multirotor ones ~180 small gemv a second each, on the calling thread), so
the pool's thread only sleeps; importing ``swarmnet.runtime.uav`` took ~40 ms less CPU with
one thread (12 alternated processes each way, 09:11 UTC, load 36: median 0.402 against
0.360 s; the radio's 0.382 against 0.333 s).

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
