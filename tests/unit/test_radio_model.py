"""Unit and statistical tests of the pure radio channel models (``swarmnet/radio/``).

Every statistical test runs on fixed seeds with an explicit (fake) clock, so it is deterministic;
each also checks that the same statistic *rejects* a wrong configuration, to show it can fail.
"""

from __future__ import annotations

import ast
import contextlib
import io
import math
import os
import random
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate, stats

from swarmnet.core import validate as core_validate
from swarmnet.radio import channel as model
from swarmnet.radio import draws as radio_draws
from swarmnet.radio import links as radio_links
from swarmnet.radio import params as radio_params
from swarmnet.radio.channel import (
    COUNTER_KEYS,
    Delivery,
    RadioChannel,
    distance_loss,
    packet_error_rate,
    path_loss_db,
)
from swarmnet.radio.params import (
    BurstParams,
    DelayParams,
    LossParams,
    PathLossParams,
    QueueParams,
    RadioParams,
    params_from_mapping,
)

ALPHA = 0.01
ORIGIN = (0.0, 0.0, 0.0)


def at_x(x: float) -> tuple[float, float, float]:
    return (x, 0.0, 0.0)


def link_outcomes(
    channel: RadioChannel, n: int, distance: float = 10.0, sender: int = 0, receiver: int = 1
) -> list[Delivery]:
    """``n`` broadcasts on one link, 0.1 s apart."""
    return [channel.transmit(0.1 * k, sender, receiver, ORIGIN, at_x(distance)) for k in range(n)]


def counts_add_up(channel: RadioChannel) -> bool:
    c = channel.counters
    return c["sent"] == c["delivered"] + sum(c[k] for k in c if k.startswith("dropped_"))


# --- defaults, range edge, test vectors --------------------------------------------------------


def test_defaults_are_the_ideal_channel() -> None:
    channel = RadioChannel(RadioParams(), seed=1)
    assert channel.transmit(2.5, 0, 1, ORIGIN, at_x(49.0)) == Delivery((2.5,), None)
    assert channel.transmit(2.5, 0, 1, ORIGIN, at_x(51.0)) == Delivery((), "range")
    assert set(COUNTER_KEYS) <= set(channel.counters)
    assert channel.counters["sent"] == 2
    assert channel.counters["delivered"] == channel.counters["dropped_range"] == 1


@pytest.mark.parametrize(
    "params",
    [
        RadioParams(),
        RadioParams(model="quadratic", range_m=80.0, loss=LossParams(edge_p=0.0)),
        RadioParams(model="ramp", range_m=30.0, loss=LossParams(edge_p=0.0, ramp_start_m=10.0)),
        RadioParams(model="logdistance", range_m=40.0, pathloss=PathLossParams(shadowing_db=0)),
    ],
)
def test_range_edge_delivered_inside_never_outside(params: RadioParams) -> None:
    eps = 1e-9
    channel = RadioChannel(params, seed=3)
    inside = [channel.transmit(k, 0, 1, ORIGIN, at_x(params.range_m - eps)) for k in range(200)]
    outside = [channel.transmit(k, 1, 0, ORIGIN, at_x(params.range_m + eps)) for k in range(200)]
    assert all(d.deliver_at == (float(k),) for k, d in enumerate(inside))
    assert all(d == Delivery((), "range") for d in outside)


def test_nan_position_is_out_of_range_not_delivered() -> None:
    channel = RadioChannel(RadioParams(), seed=0)
    assert channel.transmit(0.0, 0, 1, ORIGIN, (math.nan, 0.0, 0.0)).reason == "range"


def test_path_loss_vectors_by_hand() -> None:
    # PL = PL0 + 10 n log10(d / d0): 40 + 20 * 1 at 10 m, 40 + 20 * 2 at 100 m for n = 2.
    free = PathLossParams(ref_loss_db=40.0, exponent=2.0, ref_distance_m=1.0)
    assert path_loss_db(10.0, free) == pytest.approx(60.0)
    assert path_loss_db(100.0, free) == pytest.approx(80.0)
    # n = 3.5, d0 = 2 m, PL0 = 46 dB: at 20 m, 46 + 35 * log10(10) = 81; at 200 m, 116.
    urban = PathLossParams(ref_loss_db=46.0, exponent=3.5, ref_distance_m=2.0)
    assert path_loss_db(20.0, urban) == pytest.approx(81.0)
    assert path_loss_db(200.0, urban) == pytest.approx(116.0)
    # Flat below the reference distance (no log of zero at co-located UAVs).
    assert path_loss_db(0.0, urban) == path_loss_db(0.5, urban) == pytest.approx(46.0)


def test_per_curves_by_hand() -> None:
    logistic = PathLossParams(snr50_db=10.0, slope_db=2.0)
    assert packet_error_rate(10.0, logistic) == pytest.approx(0.5)
    # 1 / (1 + exp(ln 3)) = 1/4 at snr50 + slope * ln 3.
    assert packet_error_rate(10.0 + 2.0 * math.log(3.0), logistic) == pytest.approx(0.25)
    assert packet_error_rate(10.0 - 2.0 * math.log(3.0), logistic) == pytest.approx(0.75)
    assert packet_error_rate(1e6, logistic) == 0.0 and packet_error_rate(-1e6, logistic) == 1.0
    table = PathLossParams(
        per_curve="table", table_snr_db=(0.0, 10.0, 20.0), table_per=(1.0, 0.5, 0.0)
    )
    assert packet_error_rate(5.0, table) == pytest.approx(0.75)
    assert packet_error_rate(15.0, table) == pytest.approx(0.25)
    assert packet_error_rate(-5.0, table) == 1.0 and packet_error_rate(25.0, table) == 0.0


def test_distance_loss_vectors_by_hand() -> None:
    quad = RadioParams(model="quadratic", range_m=50.0, loss=LossParams(edge_p=0.8))
    assert distance_loss(25.0, quad) == pytest.approx(0.8 * 0.25)
    ramp = RadioParams(model="ramp", range_m=50.0, loss=LossParams(ramp_start_m=20.0))
    assert distance_loss(10.0, ramp) == 0.0
    assert distance_loss(35.0, ramp) == pytest.approx(0.5)
    # 0 dBm - (40 + 20 log10(100)) = -80 dBm; noise -90 dBm -> SNR 10 dB = snr50 -> PER 0.5.
    logd = RadioParams(
        model="logdistance",
        range_m=math.inf,
        pathloss=PathLossParams(
            tx_power_dbm=0.0, ref_loss_db=40.0, exponent=2.0, noise_dbm=-90.0, snr50_db=10.0
        ),
    )
    assert distance_loss(100.0, logd) == pytest.approx(0.5)
    assert distance_loss(10.0, logd) < 1e-6


# --- statistics with a fake clock --------------------------------------------------------------


@pytest.mark.parametrize("p", [0.05, 0.2, 0.5])
def test_iid_loss_passes_binomial_test(p: float) -> None:
    channel = RadioChannel(RadioParams(loss=LossParams(iid_p=p)), seed=2024)
    n_links, per_link = 10, 600  # 6,000 attempts over 10 independent per-link streams
    lost = 0
    for k in range(per_link):
        for receiver in range(1, n_links + 1):
            d = channel.transmit(0.1 * k, 0, receiver, ORIGIN, at_x(5.0))
            lost += d.reason == "loss"
    n = n_links * per_link
    assert channel.counters["dropped_loss"] == lost
    assert stats.binomtest(lost, n, p).pvalue > ALPHA
    # The same test rejects a 20 % wrong rate: it has the power to fail.
    assert stats.binomtest(lost, n, p * 1.2).pvalue < ALPHA


def chi_square_per_bin(lost: np.ndarray, expected: np.ndarray, variance: np.ndarray) -> float:
    """p-value of sum over bins of (observed - expected)^2 / variance against chi2(bins)."""
    statistic = float(np.sum((lost - expected) ** 2 / variance))
    return float(stats.chi2.sf(statistic, df=len(lost)))


@pytest.mark.parametrize(
    "params",
    [
        RadioParams(model="quadratic", range_m=60.0, loss=LossParams(edge_p=0.9)),
        RadioParams(model="ramp", range_m=60.0, loss=LossParams(edge_p=0.9, ramp_start_m=15.0)),
        RadioParams(model="quadratic", range_m=60.0, loss=LossParams(edge_p=0.6, iid_p=0.1)),
    ],
    ids=["quadratic", "ramp", "quadratic+iid"],
)
def test_distance_loss_per_bin_chi_square(params: RadioParams) -> None:
    rng = np.random.default_rng(7)
    distances = rng.uniform(0.0, params.range_m, size=8000)
    bins = np.minimum((distances / params.range_m * 8).astype(int), 7)

    def expected_loss(d: float) -> float:  # the model's formula, written out independently
        iid, edge = params.loss.iid_p, params.loss.edge_p
        if params.model == "quadratic":
            p = edge * (d / params.range_m) ** 2
        else:
            start = params.loss.ramp_start_m
            p = 0.0 if d <= start else edge * (d - start) / (params.range_m - start)
        return 1.0 - (1.0 - iid) * (1.0 - p)

    channel = RadioChannel(params, seed=11)
    lost = np.zeros(8)
    expected = np.zeros(8)
    variance = np.zeros(8)
    for k, (d, b) in enumerate(zip(distances, bins, strict=True)):
        outcome = channel.transmit(0.01 * k, 0, 1 + k % 5, ORIGIN, at_x(float(d)))
        p = expected_loss(float(d))
        lost[b] += outcome.reason == "loss"
        expected[b] += p
        variance[b] += p * (1.0 - p)
    keep = variance > 0  # the ramp's first bins have no loss at all: nothing to test there
    assert np.all(lost[~keep] == 0)
    assert chi_square_per_bin(lost[keep], expected[keep], variance[keep]) > ALPHA
    # Power: the same statistic rejects a model with 15 % more loss.
    assert chi_square_per_bin(lost[keep], expected[keep] * 1.15, variance[keep]) < ALPHA


def test_logdistance_with_shadowing_per_bin_chi_square() -> None:
    pl = PathLossParams(
        tx_power_dbm=10.0,
        ref_loss_db=40.0,
        exponent=2.5,
        noise_dbm=-90.0,
        shadowing_db=5.0,
        snr50_db=8.0,
        slope_db=1.5,
    )
    params = RadioParams(model="logdistance", range_m=math.inf, pathloss=pl)
    distances = [50.0, 70.0, 90.0, 110.0, 130.0, 160.0, 200.0, 250.0]

    def expected_per(d: float) -> float:
        # Mean SNR by hand, then E[PER(SNR + X)] for X ~ N(0, 5 dB) by numerical integration.
        snr = 10.0 - (40.0 + 25.0 * math.log10(d)) + 90.0
        value, _ = integrate.quad(
            lambda x: stats.norm.pdf(x, scale=5.0) / (1.0 + math.exp((snr + x - 8.0) / 1.5)),
            -60.0,
            60.0,
        )
        return float(value)

    channel = RadioChannel(params, seed=5)
    n = 1500
    lost = np.zeros(len(distances))
    for i, d in enumerate(distances):
        for k in range(n):
            lost[i] += channel.transmit(0.1 * k, 0, 1 + i, ORIGIN, at_x(d)).reason == "loss"
    p = np.array([expected_per(d) for d in distances])
    assert 0.01 < p[0] < 0.2 and p[-1] > 0.8  # the bins span the interesting part of the curve
    assert chi_square_per_bin(lost, n * p, n * p * (1 - p)) > ALPHA
    # Without shadowing the curve is much steeper: the test must tell the two apart.
    sharp = np.array([distance_loss(d, params) for d in distances]).clip(1e-3, 1 - 1e-3)
    assert chi_square_per_bin(lost, n * sharp, n * sharp * (1 - sharp)) < ALPHA


def scheduled_delays(params: RadioParams, n: int = 4000, distance: float = 30.0) -> np.ndarray:
    channel = RadioChannel(params, seed=99)
    out = []
    for k in range(n):
        t = 0.05 * k
        d = channel.transmit(t, 0, 1 + k % 4, ORIGIN, at_x(distance))
        out.append(d.deliver_at[0] - t)
    return np.array(out)


def test_uniform_jitter_passes_ks_test() -> None:
    delay = DelayParams(base_s=0.2, propagation_mps=1000.0, jitter="uniform", jitter_s=0.05)
    observed = scheduled_delays(RadioParams(delay=delay))
    mean = 0.2 + 30.0 / 1000.0  # base + d / c
    assert stats.kstest(observed, stats.uniform(loc=mean - 0.05, scale=0.1).cdf).pvalue > ALPHA
    assert stats.kstest(observed, stats.norm(loc=mean, scale=0.05 / 3**0.5).cdf).pvalue < ALPHA


def test_truncated_normal_jitter_passes_ks_test() -> None:
    delay = DelayParams(base_s=0.3, jitter="normal", jitter_s=0.04, jitter_trunc=1.5)
    observed = scheduled_delays(RadioParams(delay=delay))
    expected = stats.truncnorm(-1.5, 1.5, loc=0.3, scale=0.04)
    assert stats.kstest(observed, expected.cdf).pvalue > ALPHA
    assert observed.min() >= 0.3 - 1.5 * 0.04 and observed.max() <= 0.3 + 1.5 * 0.04
    untruncated = stats.norm(loc=0.3, scale=0.04)
    assert stats.kstest(observed, untruncated.cdf).pvalue < ALPHA


def loss_runs(outcomes: list[Delivery], reason: str) -> list[int]:
    runs, current = [], 0
    for d in outcomes:
        if d.reason == reason:
            current += 1
        elif current:
            runs.append(current)
            current = 0
    return runs


@pytest.mark.parametrize(("mean_len", "bad_fraction"), [(5.0, 0.2), (1.5, 0.1), (20.0, 0.3)])
def test_gilbert_elliott_mean_burst_length(mean_len: float, bad_fraction: float) -> None:
    burst = BurstParams(bad_fraction=bad_fraction, mean_burst_len=mean_len)
    channel = RadioChannel(RadioParams(burst=burst), seed=8)
    runs: list[int] = []
    lost = 0
    for receiver in range(1, 5):
        outcomes = link_outcomes(channel, 15000, receiver=receiver)
        runs += loss_runs(outcomes, "burst")
        lost += sum(d.reason == "burst" for d in outcomes)
    assert abs(np.mean(runs) - mean_len) <= 0.10 * mean_len
    assert abs(lost / 60000 - bad_fraction) <= 0.10 * bad_fraction
    # i.i.d. loss at the same rate has mean runs of 1 / (1 - p): clearly not bursty.
    iid = RadioChannel(RadioParams(loss=LossParams(iid_p=bad_fraction)), seed=8)
    iid_runs = loss_runs(link_outcomes(iid, 15000), "loss")
    assert np.mean(iid_runs) < 0.8 * mean_len


def reorderings(times: list[float]) -> int:
    return sum(b < a for a, b in zip(times, times[1:], strict=False))


@pytest.mark.parametrize("duplicate_p", [0.0, 0.3])
def test_fifo_never_reorders_and_without_fifo_jitter_does(duplicate_p: float) -> None:
    def arrivals(fifo: bool) -> list[float]:
        delay = DelayParams(base_s=0.1, jitter="uniform", jitter_s=0.05, fifo=fifo)
        channel = RadioChannel(RadioParams(delay=delay, duplicate_p=duplicate_p), seed=4)
        times: list[float] = []
        for k in range(3000):  # 100 Hz: jitter spans 10 send intervals
            times += channel.transmit(0.01 * k, 2, 3, ORIGIN, at_x(1.0)).deliver_at
        return times

    assert reorderings(arrivals(fifo=True)) == 0
    assert reorderings(arrivals(fifo=False)) > 100


# --- bitrate cap and queue ---------------------------------------------------------------------


def test_queue_under_capacity_adds_serialization_delay_only() -> None:
    # 100 bytes at 8 kbit/s = 0.1 s on air; one broadcast every 0.2 s never queues.
    params = RadioParams(queue=QueueParams(bitrate_bps=8000.0, message_bytes=100, capacity=2))
    channel = RadioChannel(params, seed=0)
    for k in range(50):
        t = 0.2 * k
        assert channel.transmit(t, 0, 1, ORIGIN, at_x(1.0)).deliver_at == pytest.approx((t + 0.1,))
    assert channel.counters["dropped_queue"] == 0


def test_queue_drops_when_bitrate_is_exceeded() -> None:
    # 0.1 s per broadcast, offered every 0.05 s (twice the cap), queue of 3: after the queue
    # fills, every other broadcast is dropped, and each delivered one leaves 0.1 s after the last.
    params = RadioParams(queue=QueueParams(bitrate_bps=8000.0, message_bytes=100, capacity=3))
    channel = RadioChannel(params, seed=0)
    outcomes = [
        [channel.transmit(0.05 * k, 0, r, ORIGIN, at_x(1.0)) for r in (1, 2, 3)] for k in range(400)
    ]
    for per_receiver in outcomes:  # one decision per broadcast, shared by every receiver
        assert len({d for d in per_receiver}) == 1
    dropped = sum(per[0].reason == "queue" for per in outcomes)
    assert dropped == pytest.approx(200, abs=3)
    assert channel.counters["dropped_queue"] == 3 * dropped
    departures = [per[0].deliver_at[0] for per in outcomes if per[0].deliver_at]
    assert np.allclose(np.diff(departures), 0.1)
    # A larger message given per call takes longer on air.
    big = RadioChannel(params, seed=0).transmit(0.0, 0, 1, ORIGIN, at_x(1.0), size_bytes=1000)
    assert big.deliver_at == pytest.approx((1.0,))


def test_queue_seq_tells_apart_broadcasts_at_the_same_time() -> None:
    params = RadioParams(queue=QueueParams(bitrate_bps=8000.0, message_bytes=100, capacity=2))
    channel = RadioChannel(params, seed=0)
    first = channel.transmit(0.0, 0, 1, ORIGIN, at_x(1.0), seq=1)
    again = channel.transmit(0.0, 0, 2, ORIGIN, at_x(1.0), seq=1)
    second = channel.transmit(0.0, 0, 1, ORIGIN, at_x(1.0), seq=2)
    third = channel.transmit(0.0, 0, 1, ORIGIN, at_x(1.0), seq=3)
    assert first.deliver_at == again.deliver_at == pytest.approx((0.1,))
    assert second.deliver_at == pytest.approx((0.2,))
    assert third.reason == "queue"


# --- determinism -------------------------------------------------------------------------------

RICH = RadioParams(
    model="logdistance",
    range_m=200.0,
    duplicate_p=0.1,
    loss=LossParams(iid_p=0.05),
    burst=BurstParams(bad_fraction=0.1, mean_burst_len=3.0),
    delay=DelayParams(base_s=0.05, jitter="normal", jitter_s=0.01, fifo=True),
)


def positions(n: int, k: int) -> list[tuple[float, float, float]]:
    return [(15.0 * i + math.sin(0.1 * k + i), 7.0 * (i % 3), 1.0) for i in range(n)]


def swarm_trace(
    params: RadioParams, seed: int, order_seed: int | None, only: tuple[int, int] | None = None
) -> dict[tuple[int, int], list[Delivery]]:
    """Every link's decisions over 100 ticks of an 8-UAV swarm, links evaluated in some order."""
    channel = RadioChannel(params, seed)
    shuffle = random.Random(order_seed)
    links = [(i, j) for i in range(8) for j in range(8) if i != j]
    trace: dict[tuple[int, int], list[Delivery]] = {link: [] for link in links}
    for k in range(100):
        pos = positions(8, k)
        if order_seed is not None:
            shuffle.shuffle(links)
        for i, j in [only] if only else links:
            trace[(i, j)].append(channel.transmit(0.1 * k, i, j, pos[i], pos[j]))
    return trace


def test_same_seed_same_decisions_and_other_seed_differs() -> None:
    assert swarm_trace(RICH, 42, None) == swarm_trace(RICH, 42, None)
    assert swarm_trace(RICH, 42, None) != swarm_trace(RICH, 43, None)


def test_link_decisions_do_not_depend_on_other_links_or_evaluation_order() -> None:
    reference = swarm_trace(RICH, 42, order_seed=None)
    assert swarm_trace(RICH, 42, order_seed=1) == reference
    assert swarm_trace(RICH, 42, order_seed=2) == reference
    alone = swarm_trace(RICH, 42, order_seed=None, only=(3, 5))
    assert alone[(3, 5)] == reference[(3, 5)]
    # Links are directed and each has its own stream: (5, 3) does not replay (3, 5).
    assert [d.reason for d in reference[(5, 3)]] != [d.reason for d in reference[(3, 5)]]


_DIGEST_SCRIPT = """
import hashlib
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import RadioParams, LossParams, DelayParams
p = RadioParams(loss=LossParams(iid_p=0.3), delay=DelayParams(jitter="uniform", jitter_s=0.1))
c = RadioChannel(p, seed=7)
out = [c.transmit(0.1 * k, k % 3, 3, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)) for k in range(300)]
print(hashlib.sha256(repr(out).encode()).hexdigest())
"""


def test_decisions_are_identical_across_processes_and_hash_seeds() -> None:
    root = Path(model.__file__).resolve().parents[2]
    digests = set()
    for hash_seed in ("0", "12345"):
        env = {**os.environ, "PYTHONHASHSEED": hash_seed, "PYTHONPATH": str(root)}
        result = subprocess.run(
            [sys.executable, "-c", _DIGEST_SCRIPT],
            env=env,
            capture_output=True,
            text=True,
            timeout=60,
            check=True,
        )
        digests.add(result.stdout.strip())
    assert len(digests) == 1
    namespace: dict[str, object] = {}
    with contextlib.redirect_stdout(io.StringIO()) as here:
        exec(_DIGEST_SCRIPT, namespace)
    assert digests == {here.getvalue().strip()}


# --- faults, reach, live updates ---------------------------------------------------------------


def test_partition_blackout_heal_and_reach() -> None:
    channel = RadioChannel(RadioParams(), seed=0)
    near = at_x(5.0)
    channel.partition([[0, 1], [2, 3]])
    assert channel.transmit(0.0, 0, 1, ORIGIN, near).deliver_at == (0.0,)
    assert channel.transmit(0.0, 0, 2, ORIGIN, near).reason == "partition"
    assert channel.transmit(0.0, 4, 5, ORIGIN, near).deliver_at == (0.0,)  # the unnamed rest
    assert channel.transmit(0.0, 3, 4, ORIGIN, near).reason == "partition"
    assert channel.reach(ORIGIN, near, 0, 1) and not channel.reach(ORIGIN, near, 1, 2)
    assert channel.reach(ORIGIN, near)  # without ids: range only
    channel.blackout(1)
    assert channel.transmit(1.0, 1, 0, ORIGIN, near).reason == "blackout"
    assert channel.transmit(1.0, 0, 1, ORIGIN, near).reason == "blackout"
    assert not channel.reach(ORIGIN, near, 0, 1)
    channel.heal()
    assert channel.transmit(2.0, 0, 2, ORIGIN, near).deliver_at == (2.0,)
    assert channel.transmit(2.0, 1, 0, ORIGIN, near).deliver_at == (2.0,)
    assert not channel.reach(ORIGIN, at_x(50.5), 0, 2)
    assert channel.counters["dropped_partition"] == 2 and channel.counters["dropped_blackout"] == 2
    assert counts_add_up(channel)
    with pytest.raises(ValueError, match="groups: UAV 1 is in more than one group"):
        channel.partition([[0, 1], [1, 2]])


def test_reach_uses_median_distance_loss() -> None:
    quad = RadioChannel(RadioParams(model="quadratic", range_m=50.0), seed=0)
    # edge_p = 1: loss (d / 50)^2 <= 0.5 up to 50 / sqrt(2) = 35.36 m.
    assert quad.reach(ORIGIN, at_x(35.0)) and not quad.reach(ORIGIN, at_x(36.0))
    logd = RadioChannel(
        RadioParams(
            model="logdistance",
            range_m=math.inf,
            pathloss=PathLossParams(
                tx_power_dbm=0.0, ref_loss_db=40.0, exponent=2.0, noise_dbm=-90.0, snr50_db=10.0
            ),
        ),
        seed=0,
    )
    assert logd.reach(ORIGIN, at_x(99.0)) and not logd.reach(ORIGIN, at_x(101.0))


def test_live_update_changes_the_channel_and_keeps_link_state() -> None:
    channel = RadioChannel(RadioParams(delay=DelayParams(fifo=True, base_s=1.0)), seed=0)
    assert channel.transmit(0.0, 0, 1, ORIGIN, at_x(1.0)).deliver_at == (1.0,)
    new = channel.update({"delay.base_s": 0.1}, range_m=10.0)
    assert channel.params is new and new.range_m == 10.0 and new.delay.base_s == 0.1
    # FIFO state survives: the next delivery may not overtake the one due at 1.0.
    assert channel.transmit(0.5, 0, 1, ORIGIN, at_x(1.0)).deliver_at == (1.0,)
    assert channel.transmit(0.5, 0, 1, ORIGIN, at_x(20.0)).reason == "range"
    channel.update(loss={"iid_p": 1.0})
    assert channel.transmit(2.0, 0, 1, ORIGIN, at_x(1.0)).reason == "loss"
    expected = r"^delay.jitter_s: must be a finite number >= 0, got -1.0$"
    with pytest.raises(ValueError, match=expected):
        channel.update({"delay.jitter_s": -1})
    assert channel.params.delay.jitter_s == 0.0  # a rejected update changes nothing


# --- parameters and validation -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: LossParams(iid_p=1.5), "iid_p: must be in [0, 1], got 1.5"),
        (lambda: LossParams(iid_p=math.nan), "iid_p: must be in [0, 1], got nan"),
        (lambda: RadioParams(range_m=0.0), "range_m: must be > 0, got 0.0"),
        (lambda: RadioParams(model="cone"), "model: must be one of disk, quadratic, ramp"),
        (lambda: DelayParams(jitter="pareto"), "jitter: must be one of none, uniform, normal"),
        (lambda: DelayParams(base_s=-0.1), "base_s: must be a finite number >= 0, got -0.1"),
        (lambda: BurstParams(mean_burst_len=0.5), "mean_burst_len: must be finite and >= 1"),
        (lambda: BurstParams(bad_fraction=0.9, mean_burst_len=2.0), "bad_fraction: must be in"),
        (lambda: QueueParams(capacity=0), "capacity: must be >= 1, got 0"),
        (lambda: PathLossParams(per_curve="table"), "table_per: must have as many"),
        (
            lambda: PathLossParams(
                per_curve="table", table_snr_db=(1.0, 0.0), table_per=(0.0, 1.0)
            ),
            "table_snr_db: must be strictly increasing",
        ),
        (
            lambda: RadioParams(model="ramp", loss=LossParams(ramp_start_m=60.0)),
            "loss.ramp_start_m: must be < range_m (50.0), got 60.0",
        ),
    ],
)
def test_validation_names_the_field_and_value(build: Callable[[], object], message: str) -> None:
    with pytest.raises(ValueError) as err:
        build()
    assert str(err.value).startswith(message)


def test_params_from_mapping_nested_and_dotted() -> None:
    params = params_from_mapping(
        {
            "model": "ramp",
            "range_m": 40,
            "loss": {"ramp_start_m": 10, "iid_p": 0.1},
            "delay.jitter": "uniform",
            "delay.jitter_s": 0.02,
            "pathloss": {"per_curve": "table", "table_snr_db": [0, 10], "table_per": [1, 0]},
        }
    )
    assert params.range_m == 40.0 and isinstance(params.range_m, float)
    assert params.loss == LossParams(iid_p=0.1, ramp_start_m=10.0)
    assert params.delay.jitter == "uniform" and params.delay.jitter_s == 0.02
    assert params.pathloss.table_per == (1.0, 0.0)
    assert params_from_mapping({}) == RadioParams()
    bad: list[tuple[dict[str, object], str]] = [
        ({"rnage_m": 1}, "rnage_m: unknown key"),
        ({"delay.bse_s": 1}, "delay.bse_s: unknown key"),
        ({"delay": 3}, "delay: must be a table, got 3"),
        ({"range_m": "far"}, "range_m: must be a number, got 'far'"),
        ({"delay.fifo": 1}, "delay.fifo: must be true or false, got 1"),
        ({"queue.capacity": 2.5}, "queue.capacity: must be an integer, got 2.5"),
        ({"queue": {"capacity": 0}}, "queue.capacity: must be >= 1, got 0"),
        ({"foo.bar": 1}, "foo.bar: unknown key"),
    ]
    for table, message in bad:
        with pytest.raises(ValueError) as err:
            params_from_mapping(table)
        assert str(err.value).startswith(message), table


def test_parameter_fields_are_plain_types_only() -> None:
    def check(obj: object) -> None:
        for name, value in vars(obj).items():
            if type(value) in (LossParams, PathLossParams, BurstParams, DelayParams, QueueParams):
                check(value)
            else:
                assert type(value) in (float, int, bool, str, tuple), name

    check(RadioParams())


PURE_RADIO = {
    "swarmnet.radio.params",
    "swarmnet.radio.draws",
    "swarmnet.radio.links",
    "swarmnet.core.validate",
}
"""The channel model's own modules (and the shared parameter checks it uses); each is checked
here too (numpy computes, it does no I/O)."""


@pytest.mark.parametrize(
    "module",
    [model, radio_params, radio_draws, radio_links, core_validate],
    ids=lambda m: m.__name__,
)
def test_model_module_is_pure(module: object) -> None:
    path = Path(module.__file__)  # type: ignore[attr-defined]
    tree = ast.parse(path.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            for alias in node.names:  # ``from swarmnet.radio import draws`` names the module
                name = f"{node.module}.{alias.name}"
                imported.add(name if name in PURE_RADIO else node.module or "")
    top = {name.split(".")[0] for name in imported - PURE_RADIO}
    allowed = {"__future__", "bisect", "collections", "dataclasses", "hashlib", "math", "random"}
    allowed |= {"typing", "types", "numpy"}
    assert top <= allowed, top - allowed
    assert "print(" not in path.read_text()


def test_counters_add_up_over_every_drop_reason() -> None:
    params = RadioParams(
        range_m=15.0,
        duplicate_p=0.2,
        loss=LossParams(iid_p=0.2),
        burst=BurstParams(bad_fraction=0.2),
        queue=QueueParams(bitrate_bps=8000.0, message_bytes=100, capacity=2),
    )
    channel = RadioChannel(params, seed=1)
    channel.partition([[0, 1, 2, 3], [4]])
    channel.blackout(3)
    deliveries = 0
    for k in range(300):
        for j in range(1, 5):
            d = channel.transmit(0.07 * k, 0, j, ORIGIN, at_x(10.0 * j))
            deliveries += len(d.deliver_at)
    c = channel.counters
    assert all(c[f"dropped_{r}"] > 0 for r in model.REASONS), c
    assert counts_add_up(channel)
    assert deliveries == c["delivered"] + c["duplicated"]
