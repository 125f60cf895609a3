"""The vectorized reach graph (``swarmnet.radio.reach``) agrees with ``RadioChannel.reach``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from swarmnet.radio.channel import RadioChannel, distance_loss
from swarmnet.radio.params import LossParams, PathLossParams, RadioParams
from swarmnet.radio.reach import distance_loss_array, reach_matrix

PARAMS = {
    "disk": RadioParams(range_m=30.0),
    "quadratic": RadioParams(model="quadratic", range_m=30.0, reach_max_loss=0.3),
    "ramp": RadioParams(model="ramp", range_m=30.0, loss=LossParams(edge_p=0.9, ramp_start_m=10.0)),
    "logdistance": RadioParams(model="logdistance", range_m=60.0),
    "logdistance-table": RadioParams(
        model="logdistance",
        range_m=60.0,
        pathloss=PathLossParams(
            per_curve="table", table_snr_db=(0.0, 5.0, 10.0, 20.0), table_per=(1.0, 0.6, 0.2, 0.0)
        ),
    ),
}


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_distance_loss_array_equals_the_scalar_loss(name: str) -> None:
    params = PARAMS[name]
    d = np.concatenate([np.linspace(0.0, params.range_m, 997), [params.loss.ramp_start_m]])
    scalar = np.array([distance_loss(float(x), params) for x in d])
    np.testing.assert_allclose(distance_loss_array(d, params), scalar, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", sorted(PARAMS))
def test_reach_matrix_equals_reach_pair_by_pair(name: str) -> None:
    rng = np.random.default_rng(7)
    ids = [3, 5, 8, 9, 11, 12]
    channel = RadioChannel(PARAMS[name], seed=1)
    positions = rng.uniform(-40.0, 40.0, size=(20, len(ids), 3))
    positions[4, 2] = np.nan  # a missing sample reaches nobody
    for faults in ("none", "partition", "blackout"):
        if faults == "partition":
            channel.partition([[3, 5, 8], [9, 11, 12]])
        elif faults == "blackout":
            channel.heal()
            channel.blackout(8)
        got = reach_matrix(channel, positions, ids)
        want = np.zeros_like(got)
        for k in range(len(positions)):
            for i in range(len(ids)):
                for j in range(len(ids)):
                    a, b = positions[k, i].tolist(), positions[k, j].tolist()
                    if i != j and not (math.isnan(a[0]) or math.isnan(b[0])):
                        want[k, i, j] = channel.reach(tuple(a), tuple(b), ids[i], ids[j])
        assert (got == want).all(), (name, faults)
        assert want.any() and not want.all(), "the case must have links and non-links"
