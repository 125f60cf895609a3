"""``neighbour_forces.keep_clear`` for every UAV at once, over ``NeighbourRows``.

The batched step's twin of the scalar rule (``swarmnet.core.batch_step``): the same
floating-point operations in the same order for each UAV (``tests/unit/test_keep_clear.py``
and ``tests/property/test_batch_step.py`` hold them bit-identical). The slide goes one
neighbour rank at a time, every UAV's k-th row in one vectorized pass, so each UAV's rows in
id order as the scalar rule takes them.
"""

from __future__ import annotations

import numpy as np

from swarmnet.core.neighbour_forces import SLIDE_RESIDUE_M
from swarmnet.core.neighbour_rows import NeighbourRows


def keep_clear_rows(
    velocity: np.ndarray,
    rows: NeighbourRows,
    r: np.ndarray,
    clearance: float,
    rise: tuple[np.ndarray, np.ndarray],
    braking: float = 0.0,
    lag: float = 0.0,
) -> np.ndarray:
    """``neighbour_forces.keep_clear`` per UAV: the step's vertical part within ``rise`` (N,)
    each, the slide one neighbour rank at a time (every UAV's k-th row in one go, so each
    UAV's rows in id order), then the step scaled by the smallest ``allowed / closing`` over
    the neighbours it still closes on past the clearance (a minimum, so in any order); ``r``
    (M,) the rows' distances. A UAV whose step did not slide keeps it as it came."""
    if clearance <= 0.0 or not len(r):
        return velocity
    zmin = np.where(rise[0] > 0.0, 0.0, rise[0])
    zmax = np.where(rise[1] < 0.0, 0.0, rise[1])
    vz = velocity[:, 2]
    vz = np.where(zmin > vz, zmin, vz)
    within = velocity.copy()
    within[:, 2] = np.where(zmax < vz, zmax, vz)
    # Only a neighbour nearer than clearance + 2 |v| can bind (closing <= |v| < allowed
    # beyond it; the margin covers rounding): the others are not looked at. The slide never
    # lengthens a step (each pass projects onto a convex set holding 0), so that holds after.
    # With a finite deceleration a far neighbour's share can bind too: every row is looked at.
    if braking > 0.0:
        m = np.flatnonzero(~(r < 1e-6))
    else:
        sv = within * within
        reach = clearance + 2.0 * np.sqrt(sv[:, 0] + sv[:, 1] + sv[:, 2]) * (1.0 + 1e-9) + 1e-9
        m = np.flatnonzero((r < reach[rows.owner]) & ~(r < 1e-6))
    if not len(m):
        return velocity
    owner, off, rm = rows.owner[m], rows.offset[m], r[m]
    unit = off / rm[:, None]
    allowed = _shares(rm - clearance, braking, lag, unit, rows.velocity[m])
    moved, slid = _slide(within, owner, unit, allowed, zmin, zmax)
    if slid is None:
        return velocity
    velocity = np.where(slid[:, None], moved, velocity)
    vo = velocity[owner] * off
    closing = (vo[:, 0] + vo[:, 1] + vo[:, 2]) / rm
    # A UAV that did not slide is left alone; the slide's rounding residue is ignored.
    binds = (closing > allowed + SLIDE_RESIDUE_M) & slid[owner]
    if not binds.any():
        return velocity
    ratio = allowed[binds] / closing[binds]
    factor = np.ones(len(velocity))
    np.minimum.at(factor, owner[binds], ratio)
    # x * 1.0 is x (signed zeros too): the rows nobody binds come out unchanged.
    return velocity * factor[:, None]


def _shares(
    gap: np.ndarray, braking: float, lag: float, unit: np.ndarray, theirs: np.ndarray
) -> np.ndarray:
    """``neighbour_kernel.keep_share`` row by row (the same operations): ``theirs`` (M, 3) the
    neighbours' velocities, ``unit`` the unit offsets."""
    g = np.where(gap < 0.0, 0.0, gap)
    allowed = g / 2.0
    if braking > 0.0:
        tu = theirs * unit
        along = tu[:, 0] + tu[:, 1] + tu[:, 2]
        away = np.where(along > 0.0, along, 0.0)
        room = allowed + away * away * braking / 2.0
        share = (np.sqrt(lag * lag + 2.0 * room * braking) - lag) / braking
        allowed = np.where(share < allowed, share, allowed)
    return allowed


def _slide(
    velocity: np.ndarray,
    owner: np.ndarray,
    unit: np.ndarray,
    allowed: np.ndarray,
    zmin: np.ndarray,
    zmax: np.ndarray,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The slide of ``keep_clear``: for each UAV's rows in order (``owner`` sorted), the part of
    its step closing along ``unit`` past ``allowed`` taken off, within its vertical band
    (``neighbour_kernel.slide_within``); and which UAVs slid (``None``: none). Rows of one
    rank belong to different UAVs, so a rank is one vectorized pass."""
    vu = velocity[owner] * unit
    if not ((vu[:, 0] + vu[:, 1] + vu[:, 2]) > allowed).any():
        return velocity, None  # nothing binds before the slide: nothing slides
    velocity = velocity.copy()
    slid = np.zeros(len(velocity), dtype=bool)
    first = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    rank = np.arange(len(owner)) - np.repeat(first, np.diff(np.r_[first, len(owner)]))
    for q in range(int(rank.max()) + 1):
        sel = np.flatnonzero(rank == q)
        o, u = owner[sel], unit[sel]
        vu = velocity[o] * u
        excess = (vu[:, 0] + vu[:, 1] + vu[:, 2]) - allowed[sel]
        b = excess > 0.0
        if b.any():
            ob, ub, eb = o[b], u[b], excess[b]
            velocity[ob] = _slide_within(velocity[ob], ub, eb, allowed[sel][b], zmin[ob], zmax[ob])
            slid[ob] = True
    return velocity, slid


def _slide_within(
    v: np.ndarray,
    u: np.ndarray,
    excess: np.ndarray,
    allowed: np.ndarray,
    zmin: np.ndarray,
    zmax: np.ndarray,
) -> np.ndarray:
    """``neighbour_kernel.slide_within`` row by row (the same operations)."""  # fmt: skip
    out = v - excess[:, None] * u
    nz = out[:, 2]
    past = (nz > zmax) | (nz < zmin)
    if not past.any():
        return out
    p = np.flatnonzero(past)
    vp, up = v[p], u[p]
    bound = np.where(nz[p] > zmax[p], zmax[p], zmin[p])
    h = up[:, 0] * up[:, 0] + up[:, 1] * up[:, 1]
    rest = (vp[:, 0] * up[:, 0] + vp[:, 1] * up[:, 1] + bound * up[:, 2]) - allowed[p]
    go = (h > 1e-12) & (rest > 0.0)
    hs = np.where(go, h, 1.0)
    out[p, 0] = np.where(go, vp[:, 0] - rest * up[:, 0] / hs, vp[:, 0])
    out[p, 1] = np.where(go, vp[:, 1] - rest * up[:, 1] / hs, vp[:, 1])
    out[p, 2] = bound
    return out
