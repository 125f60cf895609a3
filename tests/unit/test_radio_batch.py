"""Vectorized, sharded and one-at-a-time link decisions are identical (``swarmnet.radio.batch``).

The draws are counter-based (``swarmnet.radio.draws``), so the order links are decided in, and
whether they are decided together, must not matter: same reasons, same delivery times to the
bit, same counters.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from swarmnet.radio import batch, draws
from swarmnet.radio.batch import DELIVERED, SELF, decide, grid_pairs
from swarmnet.radio.channel import COUNTER_KEYS, REASONS, RadioChannel
from swarmnet.radio.params import (
    BurstParams,
    DelayParams,
    LossParams,
    PathLossParams,
    QueueParams,
    RadioParams,
)

N, TICKS = 12, 40
CASES = {
    "ideal": RadioParams(range_m=40.0),
    "iid + uniform jitter + fifo + dup": RadioParams(
        range_m=40.0,
        duplicate_p=0.3,
        loss=LossParams(iid_p=0.2),
        delay=DelayParams(base_s=0.05, jitter="uniform", jitter_s=0.04, fifo=True),
    ),
    "everything (logdistance)": RadioParams(
        model="logdistance",
        range_m=45.0,
        duplicate_p=0.2,
        loss=LossParams(iid_p=0.05),
        pathloss=PathLossParams(shadowing_db=6.0, snr50_db=20.0),
        burst=BurstParams(bad_fraction=0.3, mean_burst_len=3.0),
        delay=DelayParams(
            base_s=0.05, propagation_mps=299_792_458.0, jitter="normal", jitter_s=0.02, fifo=True
        ),
        queue=QueueParams(bitrate_bps=40e3, capacity=2),
    ),
    "ramp": RadioParams(model="ramp", range_m=40.0, loss=LossParams(ramp_start_m=10.0)),
    "quadratic + bursts": RadioParams(
        model="quadratic", range_m=40.0, burst=BurstParams(bad_fraction=0.2)
    ),
}


def positions(k: int) -> np.ndarray:
    """A swarm spread over ~100 m, moving, with one UAV at NaN now and then."""
    rng = np.random.default_rng(k)
    base = np.array([[15.0 * (i % 4), 20.0 * (i // 4), 5.0 + i] for i in range(N)])
    out = base + rng.normal(0.0, 6.0, size=(N, 3)) + 0.5 * k
    if k % 7 == 3:
        out[5] = math.nan
    return out


def faults(channel: RadioChannel, k: int) -> None:
    if k == 10:
        channel.partition([[0, 1, 2, 3], [4, 5]])
    if k == 20:
        channel.blackout(7)
    if k == 30:
        channel.heal()


Outcome = dict[tuple[int, int, int], tuple[str | None, tuple[float, ...]]]


def from_decisions(k: int, senders: list[int], receivers: list[int], d: batch.Decisions) -> Outcome:
    out: Outcome = {}
    for f, s in enumerate(senders):
        for r, receiver in enumerate(receivers):
            c = int(d.code[f, r])
            if c == SELF:
                continue
            if c == DELIVERED:
                times = tuple(float(x) for x in (d.first[f, r], d.second[f, r]) if x == x)
                out[(k, s, receiver)] = (None, times)
            else:
                out[(k, s, receiver)] = (REASONS[c], ())
    return out


def run_batched(params: RadioParams, shards: int, grid: bool | None) -> tuple[Outcome, object]:
    """Every tick decided in one call per shard of receivers (each shard its own channel)."""
    channels = [RadioChannel(params, seed=9) for _ in range(shards)]
    out: Outcome = {}
    for k in range(TICKS):
        pos = positions(k)
        for shard, channel in enumerate(channels):
            faults(channel, k)
            mine = [r for r in range(N) if r % shards == shard]
            d = decide(channel, np.full(N, 0.1 * k), list(range(N)), [k] * N, pos,
                       mine, pos[mine], grid=grid)  # fmt: skip
            out.update(from_decisions(k, list(range(N)), mine, d))
    return out, {key: sum(c.counters[key] for c in channels) for key in COUNTER_KEYS}


def run_scalar(params: RadioParams, order_seed: int) -> tuple[Outcome, object]:
    """Every pair through ``transmit``, one at a time, senders in order, receivers shuffled."""
    channel = RadioChannel(params, seed=9)
    shuffle = random.Random(order_seed).shuffle
    out: Outcome = {}
    for k in range(TICKS):
        faults(channel, k)
        pos = [tuple(float(x) for x in p) for p in positions(k)]
        for s in range(N):
            receivers = [r for r in range(N) if r != s]
            shuffle(receivers)
            for r in receivers:
                d = channel.transmit(0.1 * k, s, r, pos[s], pos[r], seq=k)  # type: ignore[arg-type]
                out[(k, s, r)] = (d.reason, d.deliver_at)
    return out, {key: channel.counters[key] for key in COUNTER_KEYS}


@pytest.mark.parametrize("name", list(CASES))
def test_vectorized_sharded_and_single_decisions_are_identical(name: str) -> None:
    params = CASES[name]
    one_call, counters = run_batched(params, shards=1, grid=False)
    assert run_batched(params, shards=1, grid=True) == (one_call, counters)
    sharded, sharded_counters = run_batched(params, shards=3, grid=None)
    assert sharded == one_call
    assert run_scalar(params, order_seed=1) == (one_call, counters)
    assert run_scalar(params, order_seed=2)[0] == one_call
    # Every shard makes the same per-sender queue decisions; the counts split by receiver.
    assert sharded_counters == counters
    reasons = {reason for reason, _times in one_call.values()}
    assert None in reasons and "range" in reasons  # the case exercises deliveries and culling


def test_a_wrong_draw_is_caught() -> None:
    """The comparison can fail: one purpose drawn differently changes the decisions."""
    params = CASES["iid + uniform jitter + fifo + dup"]
    reference, _ = run_scalar(params, order_seed=1)
    saved = draws.LOSS
    try:
        draws.LOSS = draws.DUPLICATE  # type: ignore[misc]
        assert run_batched(params, shards=1, grid=False)[0] != reference
    finally:
        draws.LOSS = saved  # type: ignore[misc]


def test_grid_pairs_hold_every_pair_in_range_once() -> None:
    rng = np.random.default_rng(3)
    s = rng.uniform(-200, 200, size=(300, 3))
    r = rng.uniform(-200, 200, size=(400, 3))
    r[7] = math.nan
    fi, rj = grid_pairs(s, r, 30.0)
    pairs = set(zip(fi.tolist(), rj.tolist(), strict=True))
    assert len(pairs) == len(fi)  # each once
    d = np.sqrt(((s[:, None, :] - r[None, :, :]) ** 2).sum(axis=-1))
    within = set(zip(*np.nonzero(d <= 30.0), strict=True))
    assert within <= pairs
    assert len(pairs) < 0.2 * s.shape[0] * r.shape[0]  # and it culls
    assert not any(j == 7 for _i, j in pairs)


def test_draws_scalar_and_array_give_the_same_bits() -> None:
    key = draws.link_key(draws.seed_key(5), 3, 4)
    keys = draws.link_key_array(draws.seed_key(5), np.array([3, 4]), np.array([4, 3]))
    assert int(keys[0]) == key and int(keys[1]) != key
    packets = np.arange(1000)
    pk = draws.packet_key_array(np.full(1000, keys[0]), packets)
    scalar = [draws.uniform(draws.packet_key(key, n), draws.LOSS) for n in range(1000)]
    assert draws.uniform_array(pk, draws.LOSS).tolist() == scalar
    normals = [draws.normal(draws.packet_key(key, n), draws.SHADOW) for n in range(1000)]
    assert draws.normal_array(pk, draws.SHADOW).tolist() == normals
