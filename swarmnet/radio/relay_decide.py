"""How the relay decides a tick's frames: floods bounded, then every receiver at once.

``RadioRelay.tick`` hands its pending frames here in (stamp, sender, seq) order, cut into
segments at scheduled radio events. A segment is decided in rounds of at most one frame per
sender (``swarmnet.radio.batch.decide``: the frames of a round against every receiver as
arrays), and each round's outcomes are counted per directed link in ``LINK_KEYS`` order and
reported to the ``on_decision`` hook. The deliveries come back as arrays with order numbers
as if decided frame by frame, receiver by receiver, copy by copy, so the relay's queues
deliver equal times in the order a loop over frames would have.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from swarmnet.radio.batch import DELIVERED, SELF, Decisions, decide
from swarmnet.radio.channel import COUNTER_KEYS, REASONS, Delivery, RadioChannel
from swarmnet.radio.links import LinkCounts
from swarmnet.transport import validate
from swarmnet.transport.messages import TxFrame
from swarmnet.transport.rejects import RejectCounter

LINK_KEYS = tuple(k for k in COUNTER_KEYS if k != "duplicated")
"""Per-link counters, in this order: sent, delivered, dropped_<reason> for every reason."""

DecisionHook = Callable[[TxFrame, int, Delivery], None]
"""Called as ``hook(frame, receiver, delivery)`` for every decision (measurements)."""


def without_floods(
    pending: list[TxFrame], bound: int | None, rejects: RejectCounter
) -> list[TxFrame]:
    """``pending`` (sorted) with at most ``bound`` frames per sender, the newest; the others
    are recorded in ``rejects`` as ``flood``."""
    if bound is None or len(pending) <= bound:
        return pending
    per_sender: dict[int, int] = {}
    kept = []
    for frame in reversed(pending):
        n = per_sender[frame.uav_id] = per_sender.get(frame.uav_id, 0) + 1
        if n <= bound:
            kept.append(frame)
        else:
            why = validate.Rejected("flood", f"UAV {frame.uav_id}: {n}+ frames in a tick")
            rejects.record(why)
    kept.reverse()
    return kept


def decide_segment(
    channel: RadioChannel,
    counts: LinkCounts,
    frames: list[TxFrame],
    segment: list[int],
    receivers: list[int],
    receiver_pos: np.ndarray,
    first_order: int,
    on_decision: DecisionHook | None,
) -> list[tuple[np.ndarray, ...]]:
    """Decide ``frames[segment]`` for every receiver, in rounds of one frame per sender;
    returns the deliveries as arrays (receiver index, time, order, frame position), order
    numbers from ``first_order`` as if decided frame by frame, receiver by receiver, copy by
    copy."""
    rounds: list[list[int]] = []
    seen: dict[int, int] = {}
    for pos in segment:
        n = seen[frames[pos].uav_id] = seen.get(frames[pos].uav_id, -1) + 1
        if n == len(rounds):
            rounds.append([])
        rounds[n].append(pos)
    stride = max(1, len(receivers))
    out: list[tuple[np.ndarray, ...]] = []
    for members in rounds:
        chosen = [frames[pos] for pos in members]
        result = decide(
            channel,
            np.array([f.stamp for f in chosen], np.float64),
            [f.uav_id for f in chosen],
            [f.seq for f in chosen],
            np.array([f.true_position for f in chosen], np.float64).reshape(-1, 3),
            receivers,
            receiver_pos,
        )
        count_links(channel, counts, chosen, receivers, result)
        if on_decision is not None:
            report_decisions(on_decision, chosen, receivers, result)
        fis, rjs = np.nonzero(result.code == DELIVERED)
        frame_of = np.asarray(members, np.int64)[fis]
        order = first_order + 2 * (frame_of * stride + rjs)
        out.append((rjs, result.first[fis, rjs], order, frame_of))
        again = result.second[fis, rjs]
        dup = again == again  # a duplicate (NaN otherwise)
        if dup.any():
            out.append((rjs[dup], again[dup], order[dup] + 1, frame_of[dup]))
    return out


def count_links(
    channel: RadioChannel,
    counts: LinkCounts,
    frames: list[TxFrame],
    receivers: list[int],
    result: Decisions,
) -> None:
    """Add a round's outcomes to the per-link counters (``LINK_KEYS`` order)."""
    state = channel.links
    code = result.code
    rows = np.zeros((*code.shape, len(LINK_KEYS)), np.int64)
    rows[:, :, 0] = code != SELF
    rows[:, :, 1:] = code[:, :, None] == np.arange(DELIVERED, len(REASONS), dtype=np.int8)
    li = state.indices(f.uav_id for f in frames)
    counts.add(li, state.indices(receivers), rows)


def report_decisions(
    on_decision: DecisionHook, frames: list[TxFrame], receivers: list[int], result: Decisions
) -> None:
    """Call ``on_decision`` for every (frame, receiver) of a round but a frame's own sender."""
    for f, frame in enumerate(frames):
        for r, receiver in enumerate(receivers):
            c = int(result.code[f, r])
            if c == SELF:
                continue
            if c == DELIVERED:
                times = (float(result.first[f, r]), float(result.second[f, r]))
                delivery = Delivery(tuple(t for t in times if t == t))
            else:
                delivery = Delivery((), REASONS[c])
            on_decision(frame, receiver, delivery)
