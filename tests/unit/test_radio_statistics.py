"""Statistical tests of the radio channel model: each distribution against its test.

Every test runs on fixed seeds with an explicit (fake) clock, so it is deterministic; each also
checks that the same statistic *rejects* a wrong configuration, to show it can fail.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from radio_points import ORIGIN, at_x
from scipy import integrate, stats

from swarmnet.radio.channel import (
    Delivery,
    RadioChannel,
    distance_loss,
)
from swarmnet.radio.params import (
    BurstParams,
    DelayParams,
    LossParams,
    PathLossParams,
    RadioParams,
)

ALPHA = 0.01


def link_outcomes(
    channel: RadioChannel, n: int, distance: float = 10.0, sender: int = 0, receiver: int = 1
) -> list[Delivery]:
    """``n`` broadcasts on one link, 0.1 s apart."""
    return [channel.transmit(0.1 * k, sender, receiver, ORIGIN, at_x(distance)) for k in range(n)]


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
