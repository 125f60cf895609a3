"""Which obstacle hits Algorithm 1 can feel, chosen by compiled loops: FCL asked about those.

The compiled twin of ``batch_obstacle.steering_hits`` for ``swarmnet.sim.flock_compiled``
(an FCL field): :func:`select_pairs` finds, per UAV, the obstacles that pass the scalar
``ObstacleField.within`` pre-filter (the AABB gap, the same floats) and that can add a term
to ``flock_kernel.obstacle``: a closed-form distance whose FCL floor
(``obstacle_hits.fcl_floor``'s slack) is under ``range_m``, or under the look-ahead range
and blocking the way (``flock_kernel.ray_blocked`` with the kernel's own heading floats, so
exactly the pairs the kernel finds blocking). Python asks FCL about those (the same calls as
the scalar ``within``); :func:`rank_hits` keeps the hits nearer than the look-ahead range and
puts each UAV's nearest first (stable: index order on ties, as ``list.sort``). Any hit left
out adds nothing to any sum, so the step is the scalar one bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

from swarmnet.core.obstacle_hits import FCL_SLACK_M, FCL_SLACK_REL
from swarmnet.core.obstacle_kernel import OBSTACLE_WIDTH, ray_blocked


def estimate(px: float, py: float, pz: float, obs: Any, j: int) -> float:
    """The closed-form distance of obstacle ``j`` from the point: a filter only (its floats
    need not be ``surface_hit``'s; the FCL slack is ten orders of magnitude wider)."""
    b = OBSTACLE_WIDTH * j
    zc = (obs[b + 6] + obs[b + 7]) / 2.0
    ez = abs(pz - zc) - (obs[b + 7] - obs[b + 6]) / 2.0
    if obs[b] != 0.0:
        dx, dy = px - obs[b + 1], py - obs[b + 2]
        a = math.sqrt(dx * dx + dy * dy) - obs[b + 3]
        if a > 0.0 and ez > 0.0:
            return math.sqrt(a * a + ez * ez)
        return a if a > ez else ez
    ex = abs(px - obs[b + 1]) - obs[b + 4]
    ey = abs(py - obs[b + 2]) - obs[b + 5]
    inner = ex if ex > ey else ey
    inner = inner if inner > ez else ez
    if inner <= 0.0:
        return inner
    qx, qy, qz = max(ex, 0.0), max(ey, 0.0), max(ez, 0.0)
    return math.sqrt(qx * qx + qy * qy + qz * qz)


def select_pairs(
    position: Any, velocity: Any, rows: Any, origin_x: int, origin_y: int, shape_x: int,
    shape_y: int, cell: float, aabb_lo: Any, aabb_hi: Any, obs: Any, has_goal: bool, gx: float,
    gy: float, gz: float, kp: Any, out_uav: Any, out_index: Any,
) -> int:  # fmt: skip
    """The (UAV, obstacle) pairs to ask FCL about, written into ``out_uav`` / ``out_index``
    (UAV by UAV, ascending index; room for N times the row width); returns how many.

    ``rows`` (cells + 1, width) the candidates per cell of ``ObstacleArrays.table`` for the
    look-ahead range (padded with -1, the last row empty), ``origin_*`` / ``shape_*`` its
    grid, ``aabb_lo`` / ``aabb_hi`` (M, 3) the obstacles' AABBs as ``ObstacleField`` keeps
    them."""
    r, s, tangential, look = kp[12], kp[13], kp[16], kp[17]
    max_range = r if r > look else look  # max(range_m, lookahead_m)
    r2 = max_range * max_range
    slack, rel = FCL_SLACK_M, FCL_SLACK_REL
    count = 0
    empty = rows.shape[0] - 1
    for i in range(position.shape[0]):
        px, py, pz = position[i, 0], position[i, 1], position[i, 2]
        cx = math.floor(px / cell) - origin_x
        cy = math.floor(py / cell) - origin_y
        row = empty
        if 0 <= cx < shape_x and 0 <= cy < shape_y:
            row = cx * shape_y + cy
        # The heading and reach of flock_kernel.swarm_step (the same floats).
        if has_goal:
            tx, ty, tz = gx - px, gy - py, gz - pz
            reach = math.sqrt(tx * tx + ty * ty + tz * tz)
        else:
            tx, ty = velocity[i, 0], velocity[i, 1]
            reach = math.inf
        hn = math.sqrt(tx * tx + ty * ty)
        steer = not hn < 1e-6 and tangential != 0.0
        hx, hy = (tx / hn, ty / hn) if steer else (0.0, 0.0)
        length = reach if reach < look else look
        for c in range(rows.shape[1]):
            j = rows[row, c]
            if j < 0:
                break
            # The scalar pre-filter: max(lo - p, 0.0, p - hi) per axis, squared and summed.
            g2 = 0.0
            for a in range(3):
                p = px if a == 0 else (py if a == 1 else pz)
                gap = aabb_lo[j, a] - p
                gap = 0.0 if gap < 0.0 else gap
                over = p - aabb_hi[j, a]
                gap = over if over > gap else gap
                g2 = g2 + gap * gap if a else gap * gap
            if not g2 < r2:
                continue
            est = estimate(px, py, pz, obs, j)
            floor = est - (slack + rel * abs(est))
            ask = floor < r
            if not ask and floor < max_range and steer:
                ask = ray_blocked(px, py, pz, hx, hy, length, obs, j, s)
            if ask:
                out_uav[count] = i
                out_index[count] = j
                count += 1
    return count


def rank_hits(
    uav: Any, index: Any, dist: Any, normal: Any, max_range: float, out_uav: Any,
    out_index: Any, out_dist: Any, out_normal: Any,
) -> int:  # fmt: skip
    """The pairs nearer than ``max_range``, each UAV's (pairs grouped by UAV, ascending
    index) nearest first with index order on ties, into ``out_*``; returns how many."""
    count = 0
    start = 0
    for m in range(len(uav)):
        if not dist[m] < max_range:
            continue
        if count == 0 or out_uav[count - 1] != uav[m]:
            start = count
        # Insertion after every equal or nearer hit of the same UAV (stable).
        q = count
        while q > start and out_dist[q - 1] > dist[m]:
            out_uav[q] = out_uav[q - 1]
            out_index[q] = out_index[q - 1]
            out_dist[q] = out_dist[q - 1]
            for a in range(3):
                out_normal[q, a] = out_normal[q - 1, a]
            q -= 1
        out_uav[q] = uav[m]
        out_index[q] = index[m]
        out_dist[q] = dist[m]
        for a in range(3):
            out_normal[q, a] = normal[m, a]
        count += 1
    return count
