"""Distances the figures plot: to obstacle surfaces (signed) and between UAV pairs (m)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmnet.core import metrics as m
from swarmnet.core.types import Cylinder, Obstacle


def obstacle_distance(positions: np.ndarray, obstacle: Obstacle) -> np.ndarray:
    """Signed distance from each point of ``positions`` (..., 3) to the obstacle's surface.

    Negative inside. Cylinders are vertical with a z range (capped), boxes axis-aligned; both use
    the exact signed-distance formula: outside part ``|max(q, 0)|`` plus inside part
    ``min(max(q), 0)``, where q is the per-axis excess over the half extent.
    """
    if isinstance(obstacle, Cylinder):
        radial = np.hypot(positions[..., 0] - obstacle.x, positions[..., 1] - obstacle.y)
        half_h = 0.5 * (obstacle.z_max - obstacle.z_min)
        mid_z = 0.5 * (obstacle.z_max + obstacle.z_min)
        q = np.stack([radial - obstacle.radius, np.abs(positions[..., 2] - mid_z) - half_h], -1)
    else:
        q = np.abs(positions - np.asarray(obstacle.center)) - 0.5 * np.asarray(obstacle.size)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    result: np.ndarray = outside + inside
    return result


def closest_obstacle_distance(positions: np.ndarray, obstacles: Sequence[Obstacle]) -> np.ndarray:
    """Distance (..., ) from each point to the closest obstacle surface; NaN stays NaN."""
    best = np.full(positions.shape[:-1], np.inf)
    for obstacle in obstacles:
        best = np.minimum(best, obstacle_distance(positions, obstacle))
    # A UAV without a sample (NaN) has no distance; with no obstacles at all it is inf.
    best[np.isnan(positions).any(axis=-1)] = np.nan
    return best


def pair_distances(positions: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(T, P) distances of every unordered UAV pair (``core.metrics.pair_distances``) and the
    (i, j) index pair of each column."""
    i, j = np.triu_indices(positions.shape[1], k=1)
    return m.pair_distances(positions), list(zip(i.tolist(), j.tolist(), strict=True))
