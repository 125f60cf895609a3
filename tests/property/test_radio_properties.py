"""Property tests of the radio channel: over any valid parameters and any time-ordered traffic,
delays are finite and never in the past, counters add up, FIFO never reorders, and a link's
decisions do not depend on the other links."""

from __future__ import annotations

import math
import random
from dataclasses import replace

from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.radio.channel import RadioChannel, distance_loss, packet_error_rate
from swarmnet.radio.params import (
    BurstParams,
    DelayParams,
    LossParams,
    PathLossParams,
    QueueParams,
    RadioParams,
)

unit = st.floats(0.0, 1.0)
Vec = tuple[float, float, float]


@st.composite
def radio_params(draw: st.DrawFn) -> RadioParams:
    model = draw(st.sampled_from(["disk", "quadratic", "ramp", "logdistance"]))
    range_m = draw(st.floats(1.0, 500.0))
    mean_burst_len = draw(st.floats(1.0, 50.0))
    return RadioParams(
        model=model,
        range_m=range_m,
        duplicate_p=draw(unit),
        loss=LossParams(
            iid_p=draw(unit),
            edge_p=draw(unit),
            ramp_start_m=draw(st.floats(0.0, 0.99)) * range_m,
        ),
        pathloss=PathLossParams(
            exponent=draw(st.floats(1.5, 6.0)),
            shadowing_db=draw(st.floats(0.0, 12.0)),
            slope_db=draw(st.floats(0.1, 10.0)),
        ),
        burst=BurstParams(
            bad_fraction=draw(st.floats(0.0, 1.0)) * mean_burst_len / (mean_burst_len + 1.0),
            mean_burst_len=mean_burst_len,
            loss_bad=draw(unit),
            loss_good=draw(unit),
        ),
        delay=DelayParams(
            base_s=draw(st.floats(0.0, 2.0)),
            propagation_mps=draw(st.sampled_from([math.inf, 299_792_458.0, 340.0])),
            jitter=draw(st.sampled_from(["none", "uniform", "normal"])),
            jitter_s=draw(st.floats(0.0, 1.0)),
            jitter_trunc=draw(st.floats(0.1, 4.0)),
            fifo=draw(st.booleans()),
        ),
        queue=QueueParams(
            bitrate_bps=draw(st.sampled_from([math.inf, 1e3, 1e4, 1e6])),
            message_bytes=draw(st.integers(1, 2000)),
            capacity=draw(st.integers(1, 32)),
        ),
    )


coordinate = st.floats(-300.0, 300.0)
position = st.tuples(coordinate, coordinate, coordinate)
# (time step >= 0, sender, receiver, sender position, receiver position)
call = st.tuples(st.floats(0.0, 1.0), st.integers(0, 4), st.integers(0, 4), position, position)


@settings(max_examples=150, deadline=None)
@given(radio_params(), st.integers(0, 2**63), st.lists(call, max_size=60))
def test_deliveries_are_finite_not_early_and_counters_add_up(
    params: RadioParams, seed: int, calls: list[tuple[float, int, int, Vec, Vec]]
) -> None:
    channel = RadioChannel(params, seed)
    t = 0.0
    copies = 0
    last: dict[tuple[int, int], float] = {}
    for dt, sender, receiver, p_s, p_r in calls:
        t += dt
        d = channel.transmit(t, sender, receiver, p_s, p_r)
        assert (d.reason is None) == bool(d.deliver_at)
        assert len(d.deliver_at) <= 2
        assert list(d.deliver_at) == sorted(d.deliver_at)
        for at in d.deliver_at:
            assert math.isfinite(at) and at >= t
        if d.deliver_at and params.delay.fifo:
            assert d.deliver_at[0] >= last.get((sender, receiver), -math.inf)
            last[(sender, receiver)] = d.deliver_at[-1]
        copies += len(d.deliver_at)
    c = channel.counters
    drops = sum(v for k, v in c.items() if k.startswith("dropped_"))
    assert c["sent"] == len(calls) == c["delivered"] + drops
    assert copies == c["delivered"] + c["duplicated"]


@settings(max_examples=60, deadline=None)
@given(radio_params(), st.integers(0, 2**32), st.randoms(use_true_random=False))
def test_a_links_decisions_ignore_other_links(
    params: RadioParams, seed: int, shuffler: random.Random
) -> None:
    # The sender queue is shared by design; without a cap every link is on its own.
    params = replace(params, queue=QueueParams())
    links = [(i, j) for i in range(4) for j in range(4) if i != j]
    positions: list[Vec] = [(0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (0.0, 35.0, 5.0), (60.0, 9.0, 0.0)]
    everyone = RadioChannel(params, seed)
    alone = RadioChannel(params, seed)
    for k in range(30):
        order = list(links)
        shuffler.shuffle(order)
        t = 0.1 * k
        results = {(i, j): everyone.transmit(t, i, j, positions[i], positions[j]) for i, j in order}
        assert alone.transmit(t, 1, 2, positions[1], positions[2]) == results[(1, 2)]


@given(st.floats(-1e6, 1e6), st.floats(0.1, 10.0), st.floats(-50.0, 50.0))
def test_logistic_per_is_a_probability_and_decreasing(
    snr: float, slope: float, snr50: float
) -> None:
    p = PathLossParams(slope_db=slope, snr50_db=snr50)
    per = packet_error_rate(snr, p)
    assert 0.0 <= per <= 1.0
    assert packet_error_rate(snr + 1.0, p) <= per


@given(radio_params(), st.floats(0.0, 1e4))
def test_distance_loss_is_a_probability(params: RadioParams, distance: float) -> None:
    assert 0.0 <= distance_loss(min(distance, params.range_m), params) <= 1.0


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_probabilities_outside_unit_interval_are_rejected(value: float) -> None:
    valid = 0.0 <= value <= 1.0
    try:
        LossParams(iid_p=value)
    except ValueError as err:
        assert not valid
        assert str(err).startswith("iid_p: must be in [0, 1], got ")
    else:
        assert valid
