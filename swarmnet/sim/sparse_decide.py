"""``radio.batch.decide`` for a large round without its dense F x R outputs (pure).

``decide`` fills (F, R) arrays of codes and arrival times; at 1000 UAVs that is a million
pairs a loop, nearly all range drops, and most of the loop's time. ``decide_delivered`` runs
the same steps (``radio.batch.decide_pairs``: range, draws, loss, delay, FIFO) on the pairs the
range grid finds and returns only the delivered ones, with the same per-link state updates and
the same channel counters (``radio.batch.add_counters``; the range drops counted as the rest).
It is used only where ``decide`` itself would cull with the grid and nothing else applies: no
blackout, no partition, no sender queue (``applies``); ``tests/unit/test_sim_sparse_decide.py``
checks it against ``decide`` over many rounds of lossy, bursty, duplicating, jittered, FIFO
channels."""

from __future__ import annotations

import numpy as np

from swarmnet.radio.batch import add_counters, decide_pairs, grid_pairs, uses_grid
from swarmnet.radio.channel import REASONS, RadioChannel


def applies(channel: RadioChannel, pairs: int) -> bool:
    """Whether ``decide_delivered`` gives ``decide``'s outcome for a round of ``pairs``, the
    candidates found with the range grid."""
    return uses_grid(channel, pairs) and applies_to_all_pairs(channel)


def applies_to_all_pairs(channel: RadioChannel) -> bool:
    """Whether ``decide_delivered`` gives ``decide``'s outcome when given every pair as a
    candidate (any round size): no blackout, no partition, no sender queue."""
    blackout, group = channel.link_faults()
    return not channel._queued and not blackout and not group


def decide_delivered(
    channel: RadioChannel,
    stamps: np.ndarray,
    senders: list[int],
    sender_pos: np.ndarray,
    receivers: list[int],
    receiver_pos: np.ndarray,
    candidates: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The delivered pairs of ``decide(channel, ...)``: (frame index, receiver index, first
    arrival, second arrival or NaN), in the order of the candidate pairs (the range grid's
    without ``candidates``); state and counters as ``decide`` leaves them. Only where
    ``applies``. ``candidates`` (frame index, receiver index), each pair once and no sender
    with itself, must hold every pair within range (``radio.near_pairs.NearPairs``)."""
    f_n, r_n = len(senders), len(receivers)
    s_ids, r_ids = np.asarray(senders, np.int64), np.asarray(receivers, np.int64)
    own_count = int(np.isin(s_ids, r_ids).sum()) if f_n and r_n else 0
    if candidates is None:
        fi, rj = grid_pairs(sender_pos, receiver_pos, channel._range)
        keep = s_ids[fi] != r_ids[rj]
        fi, rj = fi[keep], rj[keep]
    else:
        fi, rj = candidates
    depart = stamps.astype(np.float64)  # no queue: a broadcast departs at its stamp
    out = decide_pairs(
        channel, stamps, depart, senders, sender_pos, receivers, receiver_pos, fi, rj
    )
    sent = f_n * r_n - own_count
    delivered = int(out.delivered.sum())
    burst, loss = int(out.burst.sum()), int(out.loss.sum())
    dropped = {"range": sent - delivered - burst - loss, "burst": burst, "loss": loss}
    add_counters(
        channel, sent, delivered, out.duplicated, np.array([dropped.get(r, 0) for r in REASONS])
    )
    return out.fi[out.delivered], out.rj[out.delivered], out.first, out.second
