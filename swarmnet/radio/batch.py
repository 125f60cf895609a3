"""Vectorized link decisions: every (broadcast, receiver) pair of a round at once (pure).

``decide(channel, ...)`` gives, for F broadcasts and R receivers, what F x R calls of
``RadioChannel.transmit`` would give (same reasons, same delivery times to the bit, same
counters and link state afterwards), as arrays. A *round* holds at most one broadcast per
sender, so each directed link appears at most once and its sequential state (packet count,
Gilbert-Elliott chain, FIFO time) steps once; a caller with several broadcasts of one sender
in a tick decides them in successive rounds, in time order.

Pairs farther apart than ``range_m`` are culled first with a spatial grid of cells of the range
size: only receivers in the 27 cells around a sender are measured and drawn for, the rest are
``range`` drops (``GRID_MIN_PAIRS``). See docs/radio.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarmnet.radio import draws
from swarmnet.radio.channel import REASONS, RadioChannel
from swarmnet.radio.reach import packet_error_rate_array

DELIVERED = -1
"""``code`` of a delivered pair; ``SELF`` marks a sender's own column (no decision)."""
SELF = -2
CODE = {reason: i for i, reason in enumerate(REASONS)}
GRID_MIN_PAIRS = 20_000
"""Below this many pairs measuring all of them is cheaper than building the grid."""


@dataclass(frozen=True)
class Decisions:
    """Outcome of F x R pairs: ``code[f, r]`` (a ``REASONS`` index, ``DELIVERED`` or ``SELF``),
    arrival times ``first`` and ``second`` (NaN where there is no such copy), ascending."""

    code: np.ndarray
    first: np.ndarray
    second: np.ndarray


def grid_pairs(
    senders: np.ndarray, receivers: np.ndarray, cell_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """(f, r) index pairs whose cells (of size ``cell_m``) touch: every pair within ``cell_m``
    is among them, each once. Non-finite positions pair with nothing."""
    ok_s = np.isfinite(senders).all(axis=1)
    ok_r = np.isfinite(receivers).all(axis=1)
    fs, rs = np.flatnonzero(ok_s), np.flatnonzero(ok_r)
    if not len(fs) or not len(rs):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    cs = np.floor(senders[fs] / cell_m).astype(np.int64)
    cr = np.floor(receivers[rs] / cell_m).astype(np.int64)
    low = np.minimum(cs.min(axis=0), cr.min(axis=0)) - 1
    span = np.maximum(cs.max(axis=0), cr.max(axis=0)) - low + 2
    cs, cr = cs - low, cr - low

    def linear(c: np.ndarray) -> np.ndarray:
        return (c[:, 0] * span[1] + c[:, 1]) * span[2] + c[:, 2]

    order = np.argsort(linear(cr), kind="stable")
    sorted_keys = linear(cr)[order]
    out_f, out_r = [], []
    base = linear(cs)
    # The three cells dz = -1, 0, 1 of a (dx, dy) column are consecutive keys (z is the
    # fastest axis and never wraps: a cell's z is 1 .. span - 2), so one search each.
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            mid = base + (dx * span[1] + dy) * span[2]
            lo = np.searchsorted(sorted_keys, mid - 1, "left")
            n = np.searchsorted(sorted_keys, mid + 1, "right") - lo
            total = int(n.sum())
            if not total:
                continue
            starts = np.repeat(lo - np.cumsum(n) + n, n)
            out_f.append(np.repeat(fs, n))
            out_r.append(rs[order[starts + np.arange(total)]])
    if not out_f:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(out_f), np.concatenate(out_r)


def decide(
    channel: RadioChannel,
    stamps: np.ndarray,
    senders: list[int],
    seqs: list[int | None],
    sender_pos: np.ndarray,
    receivers: list[int],
    receiver_pos: np.ndarray,
    *,
    grid: bool | None = None,
) -> Decisions:
    """Decide F broadcasts (one per sender; ``stamps`` (F,), ``sender_pos`` (F, 3)) for R
    receivers (``receiver_pos`` (R, 3)), as ``transmit`` would; ``grid`` forces the range grid
    on or off (``None``: on for ``GRID_MIN_PAIRS`` pairs and more, with a finite range)."""
    ch = channel
    f_n, r_n = len(senders), len(receivers)
    code = np.full((f_n, r_n), CODE["range"], np.int8)
    first = np.full((f_n, r_n), math.nan)
    second = np.full((f_n, r_n), math.nan)
    s_ids, r_ids = np.asarray(senders, np.int64), np.asarray(receivers, np.int64)
    own = s_ids[:, None] == r_ids[None, :]
    open_ = ~own
    depart = stamps.astype(np.float64).copy()
    blackout, group = ch.link_faults()
    faults = bool(blackout or group)
    if faults:
        off_s = np.array([s in blackout for s in senders], bool)
        code[off_s, :] = CODE["blackout"]
        open_ &= ~off_s[:, None]
    else:
        off_s = np.zeros(f_n, bool)
    if ch._queued:
        for f in range(f_n):  # per broadcast and in order: the sender's queue is sequential
            if off_s[f]:
                continue
            queued = ch._enqueue(float(stamps[f]), senders[f], seqs[f], None)
            if queued is None:
                code[f, open_[f]] = CODE["queue"]
                open_[f] = False
            else:
                depart[f] = queued
    if faults:
        off_r = np.array([r in blackout for r in receivers], bool)
        cut = open_ & off_r[None, :]
        code[cut] = CODE["blackout"]
        open_ &= ~cut
        g_s = np.array([group.get(s, -1) for s in senders])
        g_r = np.array([group.get(r, -1) for r in receivers])
        cut = open_ & (g_s[:, None] != g_r[None, :])
        code[cut] = CODE["partition"]
        open_ &= ~cut
    if grid is None:
        grid = uses_grid(ch, f_n * r_n)
    if grid:
        fi, rj = grid_pairs(sender_pos, receiver_pos, ch._range)
        keep = open_[fi, rj]
        fi, rj = fi[keep], rj[keep]
    else:
        fi, rj = np.nonzero(open_)
    out = decide_pairs(ch, stamps, depart, senders, sender_pos, receivers, receiver_pos, fi, rj)
    code[out.fi[out.burst], out.rj[out.burst]] = CODE["burst"]
    code[out.fi[out.loss], out.rj[out.loss]] = CODE["loss"]
    fi, rj = out.fi[out.delivered], out.rj[out.delivered]
    code[fi, rj] = DELIVERED
    first[fi, rj] = out.first
    second[fi, rj] = out.second
    code[own] = SELF
    counts = np.bincount(code[~own].astype(np.int64) + 1, minlength=len(REASONS) + 1)
    add_counters(ch, f_n * r_n - int(own.sum()), int(counts[0]), out.duplicated, counts[1:])
    return Decisions(code, first, second)


def uses_grid(channel: RadioChannel, pairs: int) -> bool:
    """Whether ``decide`` culls a round of ``pairs`` with the range grid by default."""
    return pairs >= GRID_MIN_PAIRS and math.isfinite(channel._range)


@dataclass(frozen=True)
class PairOutcome:
    """What ``decide_pairs`` found for its candidate pairs: the ones in range (``fi``, ``rj``,
    the rest are range drops), masks over them of the ``burst`` and ``loss`` drops and the
    ``delivered``, the arrival times of the delivered (``first``, ``second`` or NaN) and how
    many of them were ``duplicated``."""

    fi: np.ndarray
    rj: np.ndarray
    burst: np.ndarray
    loss: np.ndarray
    delivered: np.ndarray
    first: np.ndarray
    second: np.ndarray
    duplicated: int


def decide_pairs(
    ch: RadioChannel,
    stamps: np.ndarray,
    depart: np.ndarray,
    senders: list[int],
    sender_pos: np.ndarray,
    receivers: list[int],
    receiver_pos: np.ndarray,
    fi: np.ndarray,
    rj: np.ndarray,
) -> PairOutcome:
    """The channel's steps for candidate pairs (broadcast ``fi``, receiver ``rj``) that no fault
    or queue has dropped: range, counter-based draws, burst and i.i.d./distance loss, delay,
    duplicates and FIFO order; steps every per-link state it touches (packet counts, burst
    chains, FIFO times), not the counters. ``depart`` (F,) is each broadcast's departure."""
    # Column by column (1-D gathers are several times quicker than rows of an (M, 3) array).
    d = np.zeros(len(fi))
    for axis in range(3):  # (dx*dx + dy*dy) + dz*dz, as the scalar form
        dx = np.ascontiguousarray(sender_pos[:, axis]).take(fi)
        dx -= np.ascontiguousarray(receiver_pos[:, axis]).take(rj)
        dx *= dx
        d += dx
    np.sqrt(d, out=d)
    inside = np.flatnonzero(d <= ch._range)  # NaN: False, a range drop
    fi, rj, d = fi[inside], rj[inside], d[inside]
    links = ch.links
    li, lj = links.indices(senders), links.indices(receivers)  # may grow the arrays
    size = links.count.shape[0]
    # One flat index per link into the (size, size) state arrays (each link once a round).
    flat = li[fi] * size + lj[rj]
    counts = _flat(links.count)
    packet = counts[flat]
    counts[flat] = packet + 1
    m = len(fi)
    keys: list[np.ndarray] = []

    def key_of() -> np.ndarray:
        """The pairs' packet keys, hashed only if some draw needs them."""
        if not keys:
            keys.append(draws.packet_key_array(_flat(links.key)[flat], packet))
        return keys[0]

    live = np.ones(m, bool)
    burst = np.zeros(m, bool)
    if ch._burst:
        key = key_of()
        bad_state = _flat(links.bad)
        state = bad_state[flat]
        bad = np.where(state < 0, draws.uniform_array(key, draws.BURST_START) < ch._bad_fraction,
                       state > 0)  # fmt: skip
        burst = draws.uniform_array(key, draws.BURST_LOSS) < np.where(
            bad, ch._loss_bad, ch._loss_good
        )
        step = np.where(bad, ch._stay_bad, ch._p_gb)
        bad_state[flat] = draws.uniform_array(key, draws.BURST_STEP) < step
        live &= ~burst
    loss = np.zeros(m, bool)
    p = _loss_probability(ch, d, key_of)
    if p is not None:
        # A draw only where the probability is positive (a draw has no side effect).
        chance = np.flatnonzero(live & (p > 0.0))
        if len(chance):
            loss[chance] = draws.uniform_array(key_of()[chance], draws.LOSS) < p[chance]
            live &= ~loss
    if live.all():
        t, dep = stamps[fi].astype(np.float64), depart[fi]
    else:
        rows = np.flatnonzero(live)
        d, flat, packet = d[rows], flat[rows], packet[rows]
        if keys:
            keys[0] = keys[0][rows]
        t, dep = stamps[fi[rows]].astype(np.float64), depart[fi[rows]]
    at = _arrival(ch, t, dep, d, key_of, 0)
    if ch._dup > 0.0:
        key = key_of()
        dup = draws.uniform_array(key, draws.DUPLICATE) < ch._dup
        at2 = np.where(dup, _arrival(ch, t, dep, d, key_of, 1), math.nan)
        lo = np.where(dup, np.minimum(at, at2), at)  # NaN-free: at2 is only used where dup
        hi = np.where(dup, np.maximum(at, at2), math.nan)
        at = lo
    else:
        dup = np.zeros(len(d), bool)
        hi = np.full(len(d), math.nan)
    if ch._fifo:
        last_state = _flat(links.last_at)
        last = last_state[flat]
        at = np.maximum(at, last)  # x >= last stays x: the scalar's "if first < last" clamp
        hi = np.where(dup, np.maximum(hi, last), math.nan)
        last_state[flat] = np.where(dup, hi, at)
    return PairOutcome(fi, rj, burst, loss, live, at, hi, int(dup.sum()))


def _flat(state: np.ndarray) -> np.ndarray:
    """A (size, size) link state array as one row: a view, so writes reach the state."""
    assert state.flags.c_contiguous
    return state.reshape(-1)


def add_counters(
    ch: RadioChannel, sent: int, delivered: int, duplicated: int, dropped: np.ndarray
) -> None:
    """Adds a round's outcome to the channel's counters; ``dropped`` is per ``REASONS``."""
    counters = ch.counters
    counters["sent"] += sent
    counters["delivered"] += delivered
    counters["duplicated"] += duplicated
    for reason, n in zip(REASONS, dropped, strict=True):
        if n:
            counters["dropped_" + reason] += int(n)


def _loss_probability(
    ch: RadioChannel, d: np.ndarray, key_of: Callable[[], np.ndarray]
) -> np.ndarray | None:
    """Per pair at distance ``d``: the i.i.d. loss combined with the model's distance loss
    (``None``: zero for every pair, the disk model without i.i.d. loss)."""
    if ch._iid == 0.0 and not ch._logdistance and ch.params.model not in ("quadratic", "ramp"):
        return None
    p = np.full(len(d), ch._iid)
    if ch._logdistance:
        snr = ch._snr_d0 - ch._ten_n * np.log10(np.maximum(d, ch._d0) / ch._d0)
        if ch._shadow > 0.0:
            snr = snr + ch._shadow * draws.normal_array(key_of(), draws.SHADOW)
        p = 1.0 - (1.0 - p) * (1.0 - packet_error_rate_array(snr, ch.params.pathloss))
    elif ch.params.model == "quadratic":
        k = ch.params.loss.edge_p / ch.params.range_m**2
        p = 1.0 - (1.0 - p) * (1.0 - k * d * d)
    elif ch.params.model == "ramp":
        start, edge = ch.params.loss.ramp_start_m, ch.params.loss.edge_p
        slope = edge / (ch.params.range_m - start)
        ramp = np.where(d <= start, 0.0, np.minimum(edge, slope * (d - start)))
        p = 1.0 - (1.0 - p) * (1.0 - ramp)
    return p


def _arrival(
    ch: RadioChannel,
    t: np.ndarray,
    depart: np.ndarray,
    d: np.ndarray,
    key_of: Callable[[], np.ndarray],
    copy: int,
) -> np.ndarray:
    delay = ch._base + d * ch._inv_c
    if ch._jitter:
        key = key_of()
    if ch._jitter == 1:
        delay = delay + ch._jitter_s * (
            2.0 * draws.uniform_array(key, draws.jitter_purpose(copy, 0)) - 1.0
        )
    elif ch._jitter == 2:
        x = ch._jitter_s * draws.normal_array(key, draws.jitter_purpose(copy, 0))
        attempt = 0
        redo = np.abs(x) > ch._jitter_bound
        while redo.any():  # rejection, per element, as the scalar loop
            attempt += 1
            x[redo] = ch._jitter_s * draws.normal_array(
                key[redo], draws.jitter_purpose(copy, attempt)
            )
            redo[redo] = np.abs(x[redo]) > ch._jitter_bound
        delay = delay + x
    return np.maximum(t, depart + delay)
