"""Unit tests of the pure radio channel model (``swarmnet/radio/``): range, path loss and
error curves by hand, the queue, determinism, faults and reach, live updates, counters.

The statistical tests are in ``test_radio_statistics.py``, the parameters' in
``test_radio_params.py``.
"""

from __future__ import annotations

import contextlib
import io
import math
import random

import numpy as np
import pytest
from probes import probe
from radio_points import ORIGIN, at_x

from swarmnet.radio import channel as model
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
)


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
    digests = {
        probe(_DIGEST_SCRIPT, env={"PYTHONHASHSEED": hash_seed}).strip()
        for hash_seed in ("0", "12345")
    }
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
