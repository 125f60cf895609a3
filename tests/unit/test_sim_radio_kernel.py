"""The compiled round of the sim radio decides as ``radio.batch.decide_pairs``, to the bit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.radio.channel import RadioChannel
from swarmnet.sim import compiled, radio_kernel, sparse_decide

ROOT = Path(__file__).resolve().parents[2]
CHANNELS = {
    "ideal": [],
    "ramp_bursts_uniform_jitter_duplicates": [
        'radio.model="ramp"', "radio.range_m=12", "radio.loss.ramp_start_m=3",
        "radio.loss.edge_p=0.7", "radio.loss.iid_p=0.05", "radio.burst.bad_fraction=0.1",
        "radio.burst.loss_good=0.1", "radio.delay.base_s=0.02", 'radio.delay.jitter="uniform"',
        "radio.delay.jitter_s=0.01", "radio.duplicate_p=0.2",
    ],
    "uniform_jitter_fifo_duplicates": [
        "radio.range_m=15", 'radio.delay.jitter="uniform"', "radio.delay.base_s=0.005",
        "radio.delay.jitter_s=0.02", "radio.delay.fifo=true", "radio.duplicate_p=0.3",
        "radio.delay.propagation_mps=300",
    ],
    "quadratic_iid": ['radio.model="quadratic"', "radio.range_m=10", "radio.loss.iid_p=0.2"],
    "disk_iid_bursts": ["radio.range_m=14", "radio.loss.iid_p=0.3",
                        "radio.burst.bad_fraction=0.4", "radio.burst.mean_burst_len=3"],
}  # fmt: skip


def _rounds(name: str, kernel: Any) -> None:
    params = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", overrides=CHANNELS[name]).radio
    numpy_ch, kernel_ch = RadioChannel(params, 7), RadioChannel(params, 7)
    assert radio_kernel.applies(kernel_ch)
    rng = np.random.default_rng(5)
    n = 60
    ids = sorted(rng.choice(10_000, n, replace=False).tolist())
    pos = rng.uniform(-25.0, 25.0, (n, 3))
    pos[3] = np.nan  # a position not finite: a range drop, never delivered
    rj, fi = np.divmod(np.arange(n * n, dtype=np.int64), n)
    other = fi != rj
    fi, rj = fi[other], rj[other]
    out = [np.empty(len(fi), np.int64), np.empty(len(fi), np.int64), np.empty(len(fi)),
           np.empty(len(fi))]  # fmt: skip
    delivered = duplicated = 0
    for k in range(15):
        t = 0.1 * k
        stamps = np.full(n, t)
        want = sparse_decide.decide_delivered(numpy_ch, stamps, ids, pos, ids, pos, (fi, rj))
        links = kernel_ch.links
        li = links.indices(ids)
        tallies = np.zeros(3, np.int64)
        with np.errstate(over="ignore"):  # the interpreted hash wraps as uint64 does
            m = kernel(
                fi, rj, pos, float(kernel_ch._range), li, links.count.shape[0],
                links.count.reshape(-1), links.bad.reshape(-1), links.last_at.reshape(-1),
                links.key.reshape(-1), t, t, *radio_kernel.channel_arguments(kernel_ch),
                *out, tallies,
            )  # fmt: skip
        for got, expected in zip((o[:m] for o in out), want, strict=True):
            np.testing.assert_array_equal(got, expected)
        burst = numpy_ch.counters["dropped_burst"] - kernel_ch.counters["dropped_burst"]
        loss = numpy_ch.counters["dropped_loss"] - kernel_ch.counters["dropped_loss"]
        dup = numpy_ch.counters["duplicated"] - kernel_ch.counters["duplicated"]
        assert tallies.tolist() == [burst, loss, dup]
        kernel_ch.counters.update(dropped_burst=burst, dropped_loss=loss, duplicated=dup)
        delivered += m
        duplicated += int(np.isfinite(out[3][:m]).sum())
        pos = pos + rng.normal(0.0, 0.8, pos.shape)
    for state in ("count", "bad", "last_at", "key"):
        np.testing.assert_array_equal(getattr(kernel_ch.links, state),
                                      getattr(numpy_ch.links, state))  # fmt: skip
    assert 0 < delivered < 15 * n * (n - 1)  # some delivered, some dropped: the test can fail
    if "duplicate" in name:
        assert duplicated > 0


@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_interpreted_kernel_equals_decide_pairs(name: str) -> None:
    _rounds(name, radio_kernel.decide_round)


@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_compiled_kernel_equals_decide_pairs(name: str) -> None:
    made = radio_kernel.kernels()
    if made is None:
        pytest.skip("compiling is off (SWARMNET_JIT=0 or no numba)")
    _rounds(name, made["decide_round"])


def test_not_for_transcendental_draws() -> None:
    for overrides in (['radio.model="logdistance"'],
                      ['radio.delay.jitter="normal"', "radio.delay.jitter_s=0.01"]):  # fmt: skip
        params = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", overrides=overrides).radio
        assert not radio_kernel.applies(RadioChannel(params, 1))
    assert compiled.enabled() or radio_kernel.kernels() is None


LOSSY = ["radio.loss.iid_p=0.2", "radio.burst.bad_fraction=0.2", "radio.delay.base_s=0.02",
         'radio.delay.jitter="uniform"', "radio.delay.jitter_s=0.015", "radio.duplicate_p=0.1",
         "radio.delay.fifo=true"]  # fmt: skip


@pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0")
@pytest.mark.parametrize("lossy", [True, False])
def test_a_run_is_the_same_with_the_compiled_radio(
    monkeypatch: pytest.MonkeyPatch, lossy: bool
) -> None:
    from swarmnet.sim import simulate

    more = ["groups.0.spread_m=12", "forest.clear_m=20", *(LOSSY if lossy else [])]
    scenario = load_scenario(ROOT / "worlds" / "forest9_3d.toml", uavs=40, duration_s=5.0,
                             overrides=more)  # fmt: skip
    with monkeypatch.context() as off:
        off.setenv("SWARMNET_JIT", "0")  # every compiled path off: the numpy passes
        numpy_path = simulate(scenario)
    kernel_path = simulate(scenario)
    assert kernel_path.metrics == numpy_path.metrics
    assert kernel_path.events == numpy_path.events
    assert (numpy_path.metrics["radio"]["dropped_loss"] > 0) == lossy
    assert (numpy_path.metrics["radio"]["duplicated"] > 0) == lossy
    assert numpy_path.metrics["radio"]["delivered"] > 0
