"""The radio-reach graph of whole loops at once: ``RadioChannel.reach`` over arrays (pure).

A link a-b is an edge when the distance is within ``range_m``, the median distance loss is at
most ``reach_max_loss``, neither UAV is blacked out and both are in the same partition group:
``RadioChannel.reach`` decides one pair, ``reach_matrix`` every pair of many loops with numpy
(``tests/unit/test_radio_reach.py`` checks the two agree). The loss formulas are those of
``swarmnet.radio.channel`` (``distance_loss``, ``path_loss_db``, ``packet_error_rate``), written
for arrays with the same operations in the same order.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import PathLossParams, RadioParams


def packet_error_rate_array(snr_db: np.ndarray, p: PathLossParams) -> np.ndarray:
    """``packet_error_rate`` of every element of ``snr_db``."""
    if p.per_curve == "table":
        xs, ys = np.asarray(p.table_snr_db), np.asarray(p.table_per)
        i = np.clip(np.searchsorted(xs, snr_db, side="right"), 1, len(xs) - 1)
        w = (snr_db - xs[i - 1]) / (xs[i] - xs[i - 1])
        inside = ys[i - 1] + w * (ys[i] - ys[i - 1])
        return np.where(snr_db <= xs[0], ys[0], np.where(snr_db >= xs[-1], ys[-1], inside))
    z = (snr_db - p.snr50_db) / p.slope_db
    e = np.exp(-np.abs(z))  # both branches of the scalar form, without overflow
    return np.where(z >= 0.0, e / (1.0 + e), 1.0 / (1.0 + e))


def distance_loss_array(distance_m: np.ndarray, params: RadioParams) -> np.ndarray:
    """``distance_loss`` of every element of ``distance_m`` (within range)."""
    if params.model == "disk":
        return np.zeros_like(distance_m)
    if params.model == "quadratic":
        return params.loss.edge_p * (distance_m / params.range_m) ** 2
    if params.model == "ramp":
        start = params.loss.ramp_start_m
        ramp = params.loss.edge_p * np.minimum(1.0, (distance_m - start) / (params.range_m - start))
        return np.where(distance_m <= start, 0.0, ramp)
    pl = params.pathloss
    ratio = np.maximum(distance_m, pl.ref_distance_m) / pl.ref_distance_m
    loss_db = pl.ref_loss_db + 10.0 * pl.exponent * np.log10(ratio)
    return packet_error_rate_array(pl.tx_power_dbm - loss_db - pl.noise_dbm, pl)


def reach_matrix(channel: RadioChannel, positions: np.ndarray, ids: Sequence[int]) -> np.ndarray:
    """(..., N, N) reach graph of (..., N, 3) ``positions`` under ``channel``'s state.

    UAV ``ids[i]`` is at ``positions[..., i, :]``; a NaN position reaches nobody and the
    diagonal is False.
    """
    params = channel.params
    delta = positions[..., :, None, :] - positions[..., None, :, :]
    distance = np.sqrt(np.sum(delta * delta, axis=-1))
    with np.errstate(invalid="ignore"):
        linked = distance <= params.range_m  # NaN: False
        linked &= distance_loss_array(distance, params) <= params.reach_max_loss
    blacked, groups = channel.link_faults()
    if blacked or groups:
        on = np.array([uid not in blacked for uid in ids])
        group = np.array([groups.get(uid, -1) for uid in ids])
        linked &= on[:, None] & on[None, :] & (group[:, None] == group[None, :])
    n = len(ids)
    linked[..., np.arange(n), np.arange(n)] = False
    return linked
