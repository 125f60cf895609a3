"""Every UAV's ``fly_steps`` over the fleet's arrays: the loop ``swarm sim`` runs compiled.

Only the loop over the UAVs and the moves between array rows and tuples live here; each UAV's
arithmetic is ``swarmnet.core.flight_kernel.fly_steps``, the function a UAV process runs
interpreted. Compiled with it as one family (``swarmnet.sim.compiled``); also correct, if
slow, when interpreted (the tests run it so too).
"""

from __future__ import annotations

import numpy as np

from swarmnet.core.flight_kernel import Floats, fly_steps


def body_row(b: np.ndarray) -> Floats:
    """A (17,) row as ``fly_steps``'s body tuple."""
    return (b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12],
            b[13], b[14], b[15], b[16])  # fmt: skip


def ref_row(r: np.ndarray) -> Floats:
    """A (9,) row as ``fly_steps``'s reference tuple."""
    return (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8])


def fly_fleet(
    n: int, bodies: np.ndarray, gusts: np.ndarray, draws: np.ndarray, integrals: np.ndarray,
    thrusts: np.ndarray, refs: np.ndarray, clocks: np.ndarray, plans: np.ndarray,
    done: np.ndarray, kb: Floats, kc: Floats, km: Floats,
) -> None:  # fmt: skip
    """``n`` physics steps of every UAV (row i of each array), in place.

    ``bodies`` (N, 17), ``gusts`` (N, 3), ``draws`` (N, 3 n, or N, 0 without gusts),
    ``integrals`` (N, 3), ``thrusts`` (N,), ``refs`` (N, 9), ``clocks`` (N, 3), ``plans``
    (N, 3, horizon); ``done`` (N,) gets the steps each UAV did (fewer than ``n``: its state
    became non-finite).
    """
    for i in range(bodies.shape[0]):
        g, w, c = gusts[i], integrals[i], clocks[i]
        out = fly_steps(
            n, body_row(bodies[i]), (g[0], g[1], g[2]), draws[i], (w[0], w[1], w[2]),
            ref_row(refs[i]), (c[0], c[1], c[2]), plans[i], kb, kc, km,
        )  # fmt: skip
        steps, body, gust, integral, thrust, ref, clock, _v_before = out
        done[i] = steps
        if steps == 0:
            continue
        for j in range(17):
            bodies[i, j] = body[j]
        for j in range(9):
            refs[i, j] = ref[j]
        for j in range(3):
            gusts[i, j] = gust[j]
            integrals[i, j] = integral[j]
            clocks[i, j] = clock[j]
        thrusts[i] = thrust
