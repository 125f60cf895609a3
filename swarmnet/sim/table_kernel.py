"""The neighbour tables' hear as a single pass, compiled for ``swarm sim``.

``NeighbourTables.hear`` (``swarmnet.sim.tables``) does its work as numpy passes over every
entry: at 1000 UAVs ~220,000 entries and deliveries a loop, about 30 passes (13 ms a loop).
:func:`hear_merge` does the same in one pass (5 ms: the table's 21 MB are still copied once,
into one of two sets of columns kept for it, since fresh arrays of that size cost more in page
faults than the pass), written as a plain loop for ``swarmnet.sim.compiled.twins`` (numba,
no fastmath): the same comparisons, the same ``np.rint`` and the same float operations in
the same order as the numpy code, element by element, so the same table comes out
(``tests/unit/test_sim_table_kernel.py`` checks the compiled kernel, its interpreted source
and the numpy path against each other on rounds of known, new, stale, future and jumping
entries). Without numba the numpy path runs.

:func:`hear_merge` covers a round whose deliveries hold each pair once in ascending key (the
usual case); the tables keep the numpy path for a round with repeated pairs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmnet.sim import compiled

KERNEL_MIN_ENTRIES = 20_000
"""Below this many entries and deliveries the numpy passes are as quick."""


def hear_merge(
    t_key: Any, t_stamp: Any, t_seq: Any, t_pos: Any, t_vel: Any, t_goal: Any, t_recv: Any,
    t_order: Any,
    keys: Any, stamp: Any, seq: Any, pos: Any, vel: Any, goal: Any,
    now: float, future_tolerance: float, timeout: float, period: float, slack: float,
    inserted: int,
    o_key: Any, o_stamp: Any, o_seq: Any, o_pos: Any, o_vel: Any, o_goal: Any, o_recv: Any,
    o_order: Any,
    accepted: Any, joined: Any, rejected: Any,
    prune: bool, g_key: Any, g_order: Any,
) -> tuple[int, int, int]:  # fmt: skip
    """Merge deliveries (``keys`` strictly ascending) into the table (``t_*``, sorted by key)
    as ``NeighbourTables._hear_round`` does, writing the new table into ``o_*`` (room for
    both). Sets ``accepted`` per delivery, the joined deliveries' positions into ``joined``,
    adds the refusals to ``rejected`` (stale, future, seq_jump). With ``prune`` it also
    does ``NeighbourTables.prune(now)``'s work: a kept row older than the timeout (by stamp
    or receive time) is not written but its key and order go to ``g_key``, ``g_order`` (a
    row taken in now is never stale: its stamp passed the same check, its receive time is
    ``now``). Returns (entries, joined, forgotten).

    Each output row is written in one place (a table row kept, or a delivery taken in): no
    helper calls, which would pass every array per row."""
    m = len(t_key)
    e = len(keys)
    i = 0
    j = 0
    o = 0
    nj = 0
    ng = 0
    horizon = now + future_tolerance
    while i < m or j < e:
        row = -1  # the table row to keep, if any
        take = False
        order = 0
        if j >= e or (i < m and t_key[i] < keys[j]):
            row = i
            i += 1
        else:
            s = stamp[j]
            future = s > horizon
            stale = (not future) and (now - s > timeout)
            if future:
                rejected[1] += 1
            if stale:
                rejected[0] += 1
            take = not (future or stale)
            order = inserted + j
            if i < m and t_key[i] == keys[j]:  # known
                k_seq = t_seq[i]
                newer = seq[j] > k_seq
                loops = np.rint((s - t_stamp[i]) / period)
                # np.maximum(0, loops): NaN stays NaN (and then no comparison holds).
                most = loops if (loops > 0.0 or loops != loops) else 0.0
                if take and newer and float(seq[j] - k_seq) > most + slack:
                    rejected[2] += 1
                    take = False
                take = take and newer
                order = t_order[i]
                if not take:
                    row = i
                i += 1
            elif take:
                joined[nj] = j
                nj += 1
            if take:
                accepted[j] = True
                o_key[o] = keys[j]
                o_stamp[o] = s
                o_seq[o] = seq[j]
                o_pos[o, 0] = pos[j, 0]
                o_pos[o, 1] = pos[j, 1]
                o_pos[o, 2] = pos[j, 2]
                o_vel[o, 0] = vel[j, 0]
                o_vel[o, 1] = vel[j, 1]
                o_vel[o, 2] = vel[j, 2]
                o_goal[o] = goal[j]
                o_recv[o] = now
                o_order[o] = order
                o += 1
            j += 1
        if row >= 0 and prune and (now - t_stamp[row] > timeout or now - t_recv[row] > timeout):
            g_key[ng] = t_key[row]
            g_order[ng] = t_order[row]
            ng += 1
        elif row >= 0:
            o_key[o] = t_key[row]
            o_stamp[o] = t_stamp[row]
            o_seq[o] = t_seq[row]
            o_pos[o, 0] = t_pos[row, 0]
            o_pos[o, 1] = t_pos[row, 1]
            o_pos[o, 2] = t_pos[row, 2]
            o_vel[o, 0] = t_vel[row, 0]
            o_vel[o, 1] = t_vel[row, 1]
            o_vel[o, 2] = t_vel[row, 2]
            o_goal[o] = t_goal[row]
            o_recv[o] = t_recv[row]
            o_order[o] = t_order[row]
            o += 1
    return o, nj, ng


def neighbours_pass(
    key: Any, position: Any, velocity: Any, stamp: Any, goal_distance: Any, n: int,
    own_position: Any, own_goal: Any, own_stamp: float, now: float, period: float,
    with_goal: bool, p_map: Any, p_best: Any, p_since: Any, size: int,
    progress_m: float, patience_s: float, behind_m: float,
    o_receiver: Any, o_sender: Any, o_offset: Any, o_velocity: Any, o_stalled: Any,
) -> int:  # fmt: skip
    """``NeighbourTables.neighbours`` over every entry in one pass: each entry's receiver
    and sender rank (``key``'s quotient and remainder by ``n``), its offset from its
    receiver's own position (carried forward by its age when older than ``own_stamp``), its
    velocity in m/loop and (``with_goal``) whether it is stalled, stepping the progress
    records (``p_map``: record of each key or -1; ``p_best``, ``p_since``: room for a new
    record per entry) as ``_stalled`` does. Returns the number of records after the pass."""
    inf = math.inf
    for i in range(len(key)):
        k = key[i]
        r = k // n
        o_receiver[i] = r
        o_sender[i] = k - r * n
        age = own_stamp - stamp[i]
        if age > 0.0:
            o_offset[i, 0] = (position[i, 0] + velocity[i, 0] * age) - own_position[r, 0]
            o_offset[i, 1] = (position[i, 1] + velocity[i, 1] * age) - own_position[r, 1]
            o_offset[i, 2] = (position[i, 2] + velocity[i, 2] * age) - own_position[r, 2]
        else:
            o_offset[i, 0] = position[i, 0] - own_position[r, 0]
            o_offset[i, 1] = position[i, 1] - own_position[r, 1]
            o_offset[i, 2] = position[i, 2] - own_position[r, 2]
        o_velocity[i, 0] = velocity[i, 0] * period
        o_velocity[i, 1] = velocity[i, 1] * period
        o_velocity[i, 2] = velocity[i, 2] * period
        stalled = False
        if with_goal:
            rec = p_map[k]
            if rec < 0:
                rec = size
                p_map[k] = size
                size += 1
                p_best[rec] = inf
                p_since[rec] = now
            best = p_best[rec]
            since = p_since[rec]
            distance = goal_distance[i]
            if distance <= best - progress_m or best == inf:
                since = now
                p_best[rec] = distance
                p_since[rec] = now
            stalled = now - since >= patience_s and distance - own_goal[r] > behind_m
        o_stalled[i] = stalled
    return size


FAMILY = (hear_merge, neighbours_pass)


def kernels() -> dict[str, Callable[..., Any]] | None:
    """The compiled ``hear_merge`` and ``neighbours_pass`` by name (made once per process),
    or None when compiling is off."""
    return compiled.twins_once(FAMILY)
