"""``radio.batch.decide`` for a large round without its dense F x R outputs (pure).

``decide`` fills (F, R) arrays of codes and arrival times; at 1000 UAVs that is a million
pairs a loop, nearly all range drops, and most of the loop's time. ``decide_delivered`` takes
the same steps on the pairs the range grid finds and returns only the delivered ones, with
the same per-link state updates (packet counts, burst states, FIFO times) and the same
channel counters (the range drops counted as the rest). It is used only where ``decide``
itself would cull with the grid and nothing else applies: no blackout, no partition, no
sender queue (``applies``); ``tests/unit/test_sim_sparse_decide.py`` checks it against
``decide`` over many rounds of lossy, bursty, duplicating, jittered, FIFO channels.
"""

from __future__ import annotations

import math

import numpy as np

from swarmnet.radio import draws
from swarmnet.radio.batch import GRID_MIN_PAIRS, _arrival, grid_pairs
from swarmnet.radio.channel import REASONS, RadioChannel
from swarmnet.radio.reach import packet_error_rate_array


def applies(channel: RadioChannel, pairs: int) -> bool:
    """Whether ``decide_delivered`` gives ``decide``'s outcome for a round of ``pairs``."""
    blackout, group = channel.link_faults()
    return (
        pairs >= GRID_MIN_PAIRS
        and math.isfinite(channel._range)
        and not channel._queued
        and not blackout
        and not group
    )


def decide_delivered(
    channel: RadioChannel,
    stamps: np.ndarray,
    senders: list[int],
    sender_pos: np.ndarray,
    receivers: list[int],
    receiver_pos: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The delivered pairs of ``decide(channel, ...)``: (frame index, receiver index, first
    arrival, second arrival or NaN), in no particular order; state and counters as
    ``decide`` leaves them. Only where ``applies``."""
    ch = channel
    f_n, r_n = len(senders), len(receivers)
    s_ids, r_ids = np.asarray(senders, np.int64), np.asarray(receivers, np.int64)
    own_count = int(np.isin(s_ids, r_ids).sum()) if f_n and r_n else 0
    fi, rj = grid_pairs(sender_pos, receiver_pos, ch._range)
    keep = s_ids[fi] != r_ids[rj]
    fi, rj = fi[keep], rj[keep]
    dx = sender_pos[fi, 0] - receiver_pos[rj, 0]
    dy = sender_pos[fi, 1] - receiver_pos[rj, 1]
    dz = sender_pos[fi, 2] - receiver_pos[rj, 2]
    d = np.sqrt(dx * dx + dy * dy + dz * dz)
    inside = d <= ch._range
    fi, rj, d = fi[inside], rj[inside], d[inside]
    links = ch.links
    li = links.indices(senders)[fi]
    lj = links.indices(receivers)[rj]
    packet = links.count[li, lj]
    links.count[li, lj] = packet + 1
    key = draws.packet_key_array(links.key[li, lj], packet)
    live = np.ones(len(fi), bool)
    burst_lost = 0
    if ch._burst:
        state = links.bad[li, lj]
        bad = np.where(state < 0, draws.uniform_array(key, draws.BURST_START) < ch._bad_fraction,
                       state > 0)  # fmt: skip
        lost = draws.uniform_array(key, draws.BURST_LOSS) < np.where(
            bad, ch._loss_bad, ch._loss_good
        )
        step = np.where(bad, ch._stay_bad, ch._p_gb)
        links.bad[li, lj] = draws.uniform_array(key, draws.BURST_STEP) < step
        burst_lost = int(lost.sum())
        live &= ~lost
    p = np.full(len(fi), ch._iid)
    if ch._logdistance:
        snr = ch._snr_d0 - ch._ten_n * np.log10(np.maximum(d, ch._d0) / ch._d0)
        if ch._shadow > 0.0:
            snr = snr + ch._shadow * draws.normal_array(key, draws.SHADOW)
        p = 1.0 - (1.0 - p) * (1.0 - packet_error_rate_array(snr, ch.params.pathloss))
    elif ch.params.model == "quadratic":
        k = ch.params.loss.edge_p / ch.params.range_m**2
        p = 1.0 - (1.0 - p) * (1.0 - k * d * d)
    elif ch.params.model == "ramp":
        start, edge = ch.params.loss.ramp_start_m, ch.params.loss.edge_p
        slope = edge / (ch.params.range_m - start)
        ramp = np.where(d <= start, 0.0, np.minimum(edge, slope * (d - start)))
        p = 1.0 - (1.0 - p) * (1.0 - ramp)
    lost = live & (p > 0.0) & (draws.uniform_array(key, draws.LOSS) < p)
    loss_lost = int(lost.sum())
    live &= ~lost
    fi, rj, d, key, li, lj = fi[live], rj[live], d[live], key[live], li[live], lj[live]
    t = stamps[fi].astype(np.float64)
    dep = t  # no queue: a broadcast departs at its stamp
    at = _arrival(ch, t, dep, d, key, 0)
    if ch._dup > 0.0:
        dup = draws.uniform_array(key, draws.DUPLICATE) < ch._dup
        at2 = np.where(dup, _arrival(ch, t, dep, d, key, 1), math.nan)
        lo = np.where(dup, np.minimum(at, at2), at)
        hi = np.where(dup, np.maximum(at, at2), math.nan)
        at = lo
    else:
        dup = np.zeros(len(fi), bool)
        hi = np.full(len(fi), math.nan)
    if ch._fifo:
        last = links.last_at[li, lj]
        at = np.maximum(at, last)
        hi = np.where(dup, np.maximum(hi, last), math.nan)
        links.last_at[li, lj] = np.where(dup, hi, at)
    counters = ch.counters
    sent = f_n * r_n - own_count
    delivered = len(fi)
    counters["sent"] += sent
    counters["delivered"] += delivered
    counters["duplicated"] += int(dup.sum())
    # In decide's REASONS order, each reason that occurred.
    dropped = {"range": sent - delivered - burst_lost - loss_lost, "burst": burst_lost,
               "loss": loss_lost}  # fmt: skip
    for reason in REASONS:
        if dropped.get(reason, 0):
            counters["dropped_" + reason] += dropped[reason]
    return fi, rj, at, hi
