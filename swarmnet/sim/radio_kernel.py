"""The sim radio's round of link decisions as one pass, compiled for ``swarm sim``.

``radio.batch.decide_pairs`` decides a round's candidate pairs in ~40 numpy passes (at 1000
UAVs ~8.6 ms a loop of the radio's ~13); :func:`decide_round` does the same in one pass over
the pairs, written as a plain loop for ``swarmnet.sim.compiled.twins`` (numba, no fastmath):
per pair the same distance (``(dx*dx + dy*dy) + dz*dz``, a square root), the same packet
count step, the same counter-based draws (splitmix64 on 64-bit unsigned integers wraps as
numpy's ``uint64`` does; the top 53 bits times 2**-53 is exact in both), the same burst
chain, loss, delay, uniform jitter, duplicate and FIFO arithmetic in the same order, and
numpy's ``maximum``/``minimum`` as the comparisons numpy makes. Each directed link is in a
round once, so stepping its state pair by pair is what the scatter does.

What needs a transcendental function (the log-distance model, shadowing, normal jitter: numpy's
``log``, ``log10`` and ``cos``, which a compiled ``libm`` may round differently) is not done
here: :func:`applies` says so and the caller keeps the numpy path for such a channel.
``tests/unit/test_sim_radio_kernel.py`` checks the compiled kernel, its interpreted source and
``decide_pairs`` against each other over rounds of lossy, bursty, jittered, duplicating, FIFO
channels.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmnet.radio import draws
from swarmnet.radio.channel import RadioChannel
from swarmnet.sim import compiled

_GAMMA = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TO_UNIT = 2.0**-53
_BURST_START = np.uint64(draws.BURST_START)
_BURST_LOSS = np.uint64(draws.BURST_LOSS)
_BURST_STEP = np.uint64(draws.BURST_STEP)
_LOSS = np.uint64(draws.LOSS)
_DUPLICATE = np.uint64(draws.DUPLICATE)
_JITTER_0 = np.uint64(draws.jitter_purpose(0, 0))
_JITTER_1 = np.uint64(draws.jitter_purpose(1, 0))

LOSS_NONE, LOSS_FLAT, LOSS_QUADRATIC, LOSS_RAMP = 0, 1, 2, 3
"""``decide_round``'s loss models: none, i.i.d. only, quadratic and ramp (with i.i.d.)."""


def mix(z: Any) -> Any:
    """``draws.mix`` of one ``uint64`` (wrapping arithmetic)."""
    z = z + _GAMMA
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def uniform(packet_key: Any, purpose: Any) -> float:
    """``draws.uniform`` of one packet key (``uint64``) for ``purpose`` (``uint64``)."""
    return float(mix(packet_key ^ purpose) >> _S11) * _TO_UNIT


def decide_round(
    fi: Any, rj: Any, pos: Any, range_m: float, li: Any, size: int,
    count: Any, bad_state: Any, last_state: Any, link_key: Any,
    t: float, depart: float,
    burst_on: bool, bad_fraction: float, loss_bad: float, loss_good: float, stay_bad: float,
    p_gb: float,
    loss_kind: int, iid: float, quad_k: float, ramp_start: float, ramp_edge: float,
    ramp_slope: float,
    base: float, inv_c: float, jitter_on: bool, jitter_s: float, dup_p: float, fifo: bool,
    out_f: Any, out_r: Any, out_at: Any, out_again: Any, tallies: Any,
) -> int:  # fmt: skip
    """Decide the candidate pairs (frame ``fi``, receiver ``rj``: rows of ``pos``, the
    senders' and receivers' positions, one broadcast per sender stamped ``t`` departing at
    ``depart``) as ``decide_pairs`` does, stepping the flat (size * size) link states
    (``count``, ``bad_state``, ``last_state``; ``link_key`` read) at ``li[f] * size + li[r]``.
    Writes the delivered pairs in candidate order into ``out_*`` (second arrival NaN without
    a duplicate) and adds (burst drops, loss drops, duplicated) to ``tallies``; returns how
    many were delivered."""
    n_out = 0
    # The packet key (a random read of the link's key and a hash) only for a draw.
    keyed = burst_on or loss_kind != LOSS_NONE or jitter_on or dup_p > 0.0
    key = np.uint64(0)
    for c in range(len(fi)):
        f = fi[c]
        r = rj[c]
        dx = pos[f, 0] - pos[r, 0]
        dy = pos[f, 1] - pos[r, 1]
        dz = pos[f, 2] - pos[r, 2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not d <= range_m:  # NaN: a range drop too
            continue
        flat = li[f] * size + li[r]
        packet = count[flat]
        count[flat] = packet + 1
        if keyed:
            key = mix(link_key[flat] ^ np.uint64(packet))
        if burst_on:
            state = bad_state[flat]
            bad = uniform(key, _BURST_START) < bad_fraction if state < 0 else state > 0
            burst = uniform(key, _BURST_LOSS) < (loss_bad if bad else loss_good)
            step = stay_bad if bad else p_gb
            bad_state[flat] = 1 if uniform(key, _BURST_STEP) < step else 0
            if burst:
                tallies[0] += 1
                continue
        if loss_kind != LOSS_NONE:
            p = iid
            if loss_kind == LOSS_QUADRATIC:
                p = 1.0 - (1.0 - p) * (1.0 - quad_k * d * d)
            elif loss_kind == LOSS_RAMP:
                ramp = 0.0
                if not d <= ramp_start:
                    x = ramp_slope * (d - ramp_start)
                    ramp = ramp_edge if (ramp_edge <= x or ramp_edge != ramp_edge) else x
                p = 1.0 - (1.0 - p) * (1.0 - ramp)
            if p > 0.0 and uniform(key, _LOSS) < p:
                tallies[1] += 1
                continue
        delay = base + d * inv_c
        if jitter_on:
            delay = delay + jitter_s * (2.0 * uniform(key, _JITTER_0) - 1.0)
        x = depart + delay
        at = t if (t >= x or t != t) else x  # np.maximum(t, x)
        again = math.nan
        dup = dup_p > 0.0 and uniform(key, _DUPLICATE) < dup_p
        if dup:
            tallies[2] += 1
            delay2 = base + d * inv_c
            if jitter_on:
                delay2 = delay2 + jitter_s * (2.0 * uniform(key, _JITTER_1) - 1.0)
            x2 = depart + delay2
            at2 = t if (t >= x2 or t != t) else x2
            lo = at if (at <= at2 or at != at) else at2  # np.minimum
            again = at if (at >= at2 or at != at) else at2  # np.maximum
            at = lo
        if fifo:
            last = last_state[flat]
            at = at if (at >= last or at != at) else last
            if dup:
                again = again if (again >= last or again != again) else last
                last_state[flat] = again
            else:
                last_state[flat] = at
        out_f[n_out] = f
        out_r[n_out] = r
        out_at[n_out] = at
        out_again[n_out] = again
        n_out += 1
    return n_out


def gather_deliveries(
    fi: Any, rj: Any, by_id: Any, position: Any, velocity: Any, goal_distance: Any,
    o_receiver: Any, o_sender: Any, o_position: Any, o_velocity: Any, o_goal: Any,
) -> None:  # fmt: skip
    """The delivered pairs' receiver and sender (``uav_ids`` order: ``by_id`` of the sorted
    places ``rj``, ``fi``) and the sender's odometry position, velocity and goal distance,
    copied row by row (numpy's ``take`` of (M, 3) rows is several times slower)."""
    for i in range(len(fi)):
        s = by_id[fi[i]]
        o_receiver[i] = by_id[rj[i]]
        o_sender[i] = s
        o_position[i, 0] = position[s, 0]
        o_position[i, 1] = position[s, 1]
        o_position[i, 2] = position[s, 2]
        o_velocity[i, 0] = velocity[s, 0]
        o_velocity[i, 1] = velocity[s, 1]
        o_velocity[i, 2] = velocity[s, 2]
        o_goal[i] = goal_distance[s]


FAMILY = (mix, uniform, decide_round, gather_deliveries)


def kernels() -> dict[str, Callable[..., Any]] | None:
    """The compiled family by name (made once per process), or None when compiling is off."""
    return compiled.twins_once(FAMILY)


def applies(channel: RadioChannel) -> bool:
    """Whether :func:`decide_round` decides this channel's pairs (no transcendental draws:
    not the log-distance model, no normal jitter)."""
    return not channel._logdistance and channel._jitter != 2


def loss_kind(channel: RadioChannel) -> int:
    """The ``loss_kind`` argument of :func:`decide_round` for ``channel``."""
    model = channel.params.model
    if model == "quadratic":
        return LOSS_QUADRATIC
    if model == "ramp":
        return LOSS_RAMP
    return LOSS_FLAT if channel._iid != 0.0 else LOSS_NONE


def channel_arguments(channel: RadioChannel) -> tuple[Any, ...]:
    """``decide_round``'s channel parameters (from ``burst_on`` to ``fifo``), as the numpy
    path computes them."""
    ch = channel
    p = ch.params
    quad_k = p.loss.edge_p / p.range_m**2 if p.model == "quadratic" else 0.0
    start, edge, slope = 0.0, 0.0, 0.0
    if p.model == "ramp":
        start, edge = p.loss.ramp_start_m, p.loss.edge_p
        slope = edge / (p.range_m - start)
    return (
        bool(ch._burst), ch._bad_fraction, ch._loss_bad, ch._loss_good, ch._stay_bad, ch._p_gb,
        loss_kind(ch), ch._iid, quad_k, start, edge, slope,
        ch._base, ch._inv_c, ch._jitter == 1, ch._jitter_s, ch._dup, bool(ch._fifo),
    )  # fmt: skip
