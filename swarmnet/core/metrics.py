"""Run metrics from recorded true states (pure numpy): the keys of ``metrics.json``.

Definitions follow DESIGN §6 and SwarmLab: order = mean over UAVs of the mean cosine between
its velocity and its neighbours'; union = (N - components) / (N - 1); connectivity =
lambda_2(Laplacian) / N of the radio-reach graph; "final" means the final 25 % of loops.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from swarmnet.core.geometry import horizontal_half_width, obstacle_centre
from swarmnet.core.types import Obstacle, Vec3

FINAL_FRACTION = 0.25
_MIN_SPEED = 1e-3  # m/s; slower UAVs have no direction to compare in "order"


@dataclass(frozen=True)
class Trajectory:
    """True states of a run: ``positions``/``velocities`` are (T, N, 3), NaN where absent."""

    positions: np.ndarray
    velocities: np.ndarray
    obstacle_distances: np.ndarray | Callable[[], np.ndarray]
    """The (T, N) ``obstacle_distance``, or what measures it when first read (the streaming
    evaluator's: ``metrics.json`` needs only their minimum, found without most of them)."""
    neighbour_counts: np.ndarray
    """(T, N) how many neighbours each UAV's table held."""
    reach: np.ndarray | None = None
    """(T, N, N) bool: the radio-reach graph each loop; None from the streaming evaluator
    (``swarmnet.evaluation.reach_graphs`` computes it from the positions)."""

    @functools.cached_property
    def obstacle_distance(self) -> np.ndarray:
        """(T, N) signed distance from each UAV to the nearest obstacle surface (inf if none)."""
        given = self.obstacle_distances
        return given if isinstance(given, np.ndarray) else given()


def final_slice(n_loops: int) -> slice:
    """The loops of the final quarter of a run (what lattice metrics average over)."""
    return slice(int(n_loops * (1.0 - FINAL_FRACTION)), n_loops)


def pair_distances(positions: np.ndarray) -> np.ndarray:
    """(T, P) distances of every unordered pair, pairs in ``itertools.combinations`` order."""
    n = positions.shape[1]
    i, j = np.triu_indices(n, k=1)
    return np.linalg.norm(positions[:, i] - positions[:, j], axis=2)


def lattice_stats(positions: np.ndarray, separation_m: float) -> dict[str, float | None]:
    """Mean and std of neighbour-pair distances (pairs within ``d``) over the final 25 %."""
    if positions.shape[1] < 2:
        return {"edge_mean_m": None, "edge_std_m": None}
    d = pair_distances(positions[final_slice(len(positions))])
    edges = d[np.isfinite(d) & (d < separation_m)]
    if edges.size == 0:
        return {"edge_mean_m": None, "edge_std_m": None}
    return {"edge_mean_m": float(edges.mean()), "edge_std_m": float(edges.std())}


def collisions(positions: np.ndarray, uav_radius: float) -> tuple[float | None, int]:
    """Smallest pair distance ever, and pairs that ever came closer than ``2 * radius``."""
    if positions.shape[1] < 2:
        return None, 0
    d = pair_distances(positions)
    closest = np.nanmin(d, axis=0)
    return float(np.nanmin(closest)), int(np.sum(closest < 2.0 * uav_radius))


def components(reach: np.ndarray) -> int:
    """Connected components of one (N, N) adjacency matrix (NaN-free, symmetric)."""
    n = reach.shape[0]
    seen = np.zeros(n, dtype=bool)
    count = 0
    for start in range(n):
        if seen[start]:
            continue
        count += 1
        stack = [start]
        seen[start] = True
        while stack:
            k = stack.pop()
            for m in np.flatnonzero(reach[k] & ~seen):
                seen[m] = True
                stack.append(int(m))
    return count


def connectivity(reach: np.ndarray) -> float:
    """lambda_2 of the graph Laplacian divided by N (0 when disconnected)."""
    n = reach.shape[0]
    if n < 2:
        return 0.0
    a = reach.astype(float)
    np.fill_diagonal(a, 0.0)
    laplacian = np.diag(a.sum(axis=1)) - a
    eigenvalues = np.sort(np.linalg.eigvalsh(laplacian))
    return float(max(eigenvalues[1], 0.0) / n)


def order(velocities: np.ndarray, reach: np.ndarray) -> float | None:
    """Mean over UAVs of the mean cosine between its velocity and its neighbours' (one loop)."""
    speed = np.linalg.norm(velocities, axis=1)
    moving = speed > _MIN_SPEED
    unit = np.where(moving[:, None], velocities / np.maximum(speed, _MIN_SPEED)[:, None], 0.0)
    cos = unit @ unit.T
    per_uav = []
    for i in range(len(velocities)):
        mask = reach[i] & moving & moving[i]
        mask[i] = False
        if mask.any():
            per_uav.append(float(cos[i, mask].mean()))
    return float(np.mean(per_uav)) if per_uav else None


def order_grouped(velocities: np.ndarray, reach: np.ndarray) -> float | None:
    """``order``'s number, bit for bit, without its Python loop over the UAVs.

    Each UAV's cosines are the entries of its row of ``cos`` under its mask, as ``order``
    takes them; the rows with the same count are stacked into one C-contiguous block and
    averaged along it, which numpy sums row by row exactly as it sums each row alone
    (``tests/unit/test_evaluator.py`` checks the bits). A flock mostly has one or a few
    counts, so a loop costs a few array steps instead of N means.
    """
    speed = np.linalg.norm(velocities, axis=1)
    moving = speed > _MIN_SPEED
    unit = np.where(moving[:, None], velocities / np.maximum(speed, _MIN_SPEED)[:, None], 0.0)
    cos = unit @ unit.T
    mask = reach & moving[None, :] & moving[:, None]
    np.fill_diagonal(mask, False)
    counts = mask.sum(axis=1)
    values = cos[mask]  # row by row, each row's in column order: what cos[i, mask[i]] holds
    starts = np.cumsum(counts) - counts
    per_uav = np.zeros(len(counts))
    # The counts present, ascending, as np.unique gives them; np.unique's plain path
    # imports numpy.ma (~20-40 ms of a run's start-up) to look for a mask.
    for c in np.flatnonzero(np.bincount(counts)).tolist():
        if c:
            rows = np.flatnonzero(counts == c)
            block = values[starts[rows][:, None] + np.arange(c)]
            per_uav[rows] = block.mean(axis=1)
    has = counts > 0
    return float(np.mean(per_uav[has])) if has.any() else None


def swarm_metrics(trajectory: Trajectory) -> dict[str, float | int | None]:
    """order, union, connectivity (final 25 % means) and components (at the end)."""
    if trajectory.reach is None:
        raise ValueError("swarm_metrics needs trajectory.reach")
    t_final = final_slice(len(trajectory.positions))
    n = trajectory.positions.shape[1]
    orders = [
        order(v, r)
        for v, r in zip(trajectory.velocities[t_final], trajectory.reach[t_final], strict=True)
    ]
    valid_orders = [o for o in orders if o is not None]
    comps = [components(r) for r in trajectory.reach[t_final]]
    unions = [(n - c) / (n - 1) if n > 1 else 1.0 for c in comps]
    conns = [connectivity(r) for r in trajectory.reach[t_final]]
    return {
        "order": float(np.mean(valid_orders)) if valid_orders else None,
        "union": float(np.mean(unions)),
        "connectivity": float(np.mean(conns)),
        "components": components(trajectory.reach[-1]),
    }


def goal_metrics(positions: np.ndarray, goal: Vec3, tolerance: float) -> dict[str, object]:
    """UAVs within tolerance of the goal at the end, and max - min goal distance then."""
    final = positions[-1]
    alive = np.all(np.isfinite(final), axis=1)
    d = np.linalg.norm(final[alive] - np.asarray(goal), axis=1)
    reached = int(np.sum(d <= tolerance))
    return {
        "reached": reached,
        "reached_all": bool(reached == int(alive.sum()) and reached > 0),
        "distance_spread_m": float(d.max() - d.min()) if d.size else None,
        "distance_mean_m": float(d.mean()) if d.size else None,
    }


def passing_sides(
    positions: np.ndarray,
    obstacle: Obstacle,
    start: Vec3,
    goal: Vec3,
    window_m: float,
) -> list[int]:
    """For each UAV that passed ``obstacle``: -1 / +1 for its right / left side, 0 if not near.

    "Passing" is crossing the line through the obstacle's centre, across the travel
    direction (start centroid to goal); near means within its half-width + ``window_m``.
    """
    travel = np.array([goal[0] - start[0], goal[1] - start[1]], dtype=float)
    norm = float(np.hypot(*travel))
    if norm < 1e-9:
        return []
    travel /= norm
    across = np.array([-travel[1], travel[0]])
    centre = np.array(obstacle_centre(obstacle, 0.0)[:2])
    half = horizontal_half_width(obstacle, (float(across[0]), float(across[1]), 0.0))
    sides = []
    for i in range(positions.shape[1]):
        xy = positions[:, i, :2]
        ahead = (xy - centre) @ travel
        ok = np.isfinite(ahead)
        crossing = np.flatnonzero(ok[:-1] & ok[1:] & (ahead[:-1] < 0) & (ahead[1:] >= 0))
        if crossing.size == 0:
            continue
        lateral = float((xy[crossing[0] + 1] - centre) @ across)
        sides.append(0 if abs(lateral) > half + window_m else (1 if lateral > 0 else -1))
    return sides


def side_split(
    positions: np.ndarray,
    obstacles: Sequence[Obstacle],
    start: Vec3,
    goal: Vec3 | None,
    window_m: float,
) -> bool:
    """Whether some obstacle was passed by UAVs on both of its sides."""
    if goal is None:
        return False
    for obstacle in obstacles:
        sides = set(passing_sides(positions, obstacle, start, goal, window_m))
        if {-1, 1} <= sides:
            return True
    return False


def trajectory_sha256(positions: np.ndarray, velocities: np.ndarray) -> str:
    """SHA-256 of the true states as little-endian float64 (the determinism fingerprint)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(positions, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(velocities, dtype="<f8").tobytes())
    return h.hexdigest()
