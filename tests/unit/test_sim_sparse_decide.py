"""The sim's sparse ``decide`` gives the dense ``radio.batch.decide``'s outcome, to the bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.radio.batch import DELIVERED, decide
from swarmnet.radio.channel import RadioChannel
from swarmnet.sim import sparse_decide

ROOT = Path(__file__).resolve().parents[2]
CHANNELS = {
    "ramp_bursts_uniform_jitter_duplicates": [
        'radio.model="ramp"', "radio.range_m=12", "radio.loss.ramp_start_m=3",
        "radio.loss.edge_p=0.7", "radio.loss.iid_p=0.05", "radio.burst.bad_fraction=0.1",
        "radio.delay.base_s=0.02", 'radio.delay.jitter="uniform"', "radio.delay.jitter_s=0.01",
        "radio.duplicate_p=0.2",
    ],
    "logdistance_normal_jitter_fifo": [
        'radio.model="logdistance"', "radio.range_m=15", 'radio.delay.jitter="normal"',
        "radio.delay.base_s=0.03", "radio.delay.jitter_s=0.02", "radio.delay.fifo=true",
        "radio.duplicate_p=0.3",
    ],
    "quadratic_iid": ['radio.model="quadratic"', "radio.range_m=10", "radio.loss.iid_p=0.2"],
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(CHANNELS))
def test_sparse_rounds_equal_dense_rounds(name: str) -> None:
    params = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", overrides=CHANNELS[name]).radio
    dense, sparse = RadioChannel(params, 7), RadioChannel(params, 7)
    rng = np.random.default_rng(3)
    n = 180
    ids = sorted(rng.choice(10_000, n, replace=False).tolist())
    pos = rng.uniform(-40.0, 40.0, (n, 3))
    assert sparse_decide.applies(sparse, n * n)
    delivered = 0
    for k in range(12):
        stamps = np.full(n, 0.1 * k)
        d = decide(dense, stamps, ids, [k] * n, pos, ids, pos)
        fi, rj = np.nonzero(d.code == DELIVERED)
        sf, sr, at, hi = sparse_decide.decide_delivered(sparse, stamps, ids, pos, ids, pos)
        by = np.lexsort((sr, sf))
        np.testing.assert_array_equal(sf[by], fi)
        np.testing.assert_array_equal(sr[by], rj)
        np.testing.assert_array_equal(at[by], d.first[fi, rj])
        np.testing.assert_array_equal(hi[by], d.second[fi, rj])
        assert sparse.counters == dense.counters
        delivered += len(fi)
        pos = pos + rng.normal(0.0, 0.5, pos.shape)
    for name_ in ("count", "bad", "last_at", "key"):
        np.testing.assert_array_equal(getattr(sparse.links, name_), getattr(dense.links, name_))
    assert 0 < delivered < 12 * n * (n - 1)  # some delivered, some dropped: the test can fail


def test_not_used_with_faults_queues_or_small_rounds() -> None:
    scenario = load_scenario(ROOT / "worlds" / "nav_3d_5.toml", overrides=["radio.range_m=20"])
    channel = RadioChannel(scenario.radio, 1)
    assert sparse_decide.applies(channel, 200 * 200)
    assert not sparse_decide.applies(channel, 100 * 100)
    queued = load_scenario(
        ROOT / "worlds" / "nav_3d_5.toml", overrides=["radio.queue.bitrate_bps=1e5"]
    )
    assert not sparse_decide.applies(RadioChannel(queued.radio, 1), 200 * 200)
