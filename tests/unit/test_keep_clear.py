"""The clearance rule (issue 12): no step closes on a neighbour past ``clearance_m``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.core import neighbour_kernel as nk
from swarmnet.core.flocking import swarm_step
from swarmnet.core.keep_clear_rows import keep_clear_rows
from swarmnet.core.neighbour_forces import Neighbour, keep_clear
from swarmnet.core.neighbour_rows import NeighbourRows
from swarmnet.core.params import SeparationParams, SwarmParams
from swarmnet.core.types import Vec3, add, scale, sub

CLEAR = SeparationParams().clearance_m


def nb(i: int, offset: Vec3, v: Vec3 = (0.0, 0.0, 0.0)) -> Neighbour:
    return Neighbour(i, offset, v)


def assert_keeps_every_share(step: Vec3, out: Vec3, nbs: list[Neighbour], tol: float) -> None:
    """``out`` is no longer than ``step`` and closes on no neighbour past its share."""
    assert math.hypot(*out) <= math.hypot(*step) * (1 + 1e-12) + 1e-15
    for n in nbs:
        r = math.hypot(*n.offset)
        if r < 1e-6:
            continue
        closing = sum(s * o for s, o in zip(out, n.offset, strict=True)) / r
        assert closing <= max(r - CLEAR, 0.0) / 2 + tol


def test_a_step_toward_a_neighbour_closes_at_most_half_the_gap_above_the_clearance() -> None:
    r = CLEAR + 0.2
    step = keep_clear((0.2, 0.0, 0.0), [nb(1, (r, 0.0, 0.0))], CLEAR)
    assert step == pytest.approx((0.1, 0.0, 0.0))
    # It slides: a slanted step loses only its excess toward the neighbour, not its sideways
    # part (a UAV held by a neighbour ahead still moves across it).
    slanted = keep_clear((0.2, 0.1, 0.0), [nb(1, (r, 0.0, 0.0))], CLEAR)
    assert slanted == pytest.approx((0.1, 0.1, 0.0))


def test_moving_away_from_or_past_a_neighbour_is_not_limited() -> None:
    close = [nb(1, (CLEAR - 0.2, 0.0, 0.0))]  # already inside the clearance
    assert keep_clear((-0.2, 0.0, 0.0), close, CLEAR) == (-0.2, 0.0, 0.0)
    assert keep_clear((0.0, 0.2, 0.0), close, CLEAR) == (0.0, 0.2, 0.0)
    # Far neighbours do not bind: a full step toward one leaves more than the clearance.
    far = [nb(1, (CLEAR + 0.41, 0.0, 0.0))]
    assert keep_clear((0.2, 0.0, 0.0), far, CLEAR) == (0.2, 0.0, 0.0)


def test_inside_the_clearance_a_closing_step_stops_and_zero_turns_it_off() -> None:
    close = [nb(1, (CLEAR - 0.2, 0.0, 0.0))]
    assert keep_clear((0.2, 0.05, 0.0), close, CLEAR) == pytest.approx((0.0, 0.05, 0.0))
    assert keep_clear((0.2, 0.0, 0.0), close, CLEAR) == pytest.approx((0.0, 0.0, 0.0))
    assert keep_clear((0.2, 0.05, 0.0), close, 0.0) == (0.2, 0.05, 0.0)


def test_one_factor_satisfies_every_neighbour() -> None:
    # Two neighbours ahead on either side: the tighter one sets the factor.
    nbs = [nb(1, (1.3, 0.3, 0.0)), nb(2, (1.1, -0.3, 0.0))]
    step = keep_clear((0.2, 0.0, 0.0), nbs, CLEAR)
    for n in nbs:
        r = math.dist((0.0, 0.0, 0.0), n.offset)
        closing = sum(s * o for s, o in zip(step, n.offset, strict=True)) / r
        assert closing <= (r - CLEAR) / 2 + 1e-12
    assert step[0] > 0.0


@given(
    st.tuples(*[st.floats(-0.5, 0.5)] * 3),
    st.lists(st.tuples(*[st.floats(-3.0, 3.0)] * 3), max_size=8),
)
@settings(max_examples=400, deadline=None)
def test_after_the_slide_and_the_factor_no_neighbour_is_closed_on_past_its_share(
    step: Vec3, offsets: list[Vec3]
) -> None:
    # The slide alone can put back closing on an earlier neighbour; the factor after it
    # holds every neighbour to its share, and the step is never longer than it was.
    nbs = [nb(i, o) for i, o in enumerate(offsets)]
    assert_keeps_every_share(step, keep_clear(step, nbs, CLEAR), nbs, 1e-12)


def test_the_slide_in_id_order_then_the_factor() -> None:
    # Two neighbours ahead, 45 degrees to either side, both inside the step's reach: sliding
    # along the first turns the step onto the second; the factor then stops what is left.
    d = CLEAR + 0.1
    nbs = [nb(1, (d / 2**0.5, d / 2**0.5, 0.0)), nb(2, (d / 2**0.5, -d / 2**0.5, 0.0))]
    out = keep_clear((0.3, 0.0, 0.0), nbs, CLEAR)
    assert out[0] > 0.0 and out[0] == pytest.approx(0.05 * 2**0.5)
    assert abs(out[1]) < 1e-12


def test_a_pair_driven_at_each_other_stays_the_clearance_apart() -> None:
    # Both fly at the loop distance straight at each other, every loop: with the rule on
    # both sides they close on the clearance and never pass it.
    a: Vec3 = (0.0, 0.0, 0.0)
    b: Vec3 = (3.0, 0.4, 0.0)
    for _ in range(100):
        r = math.dist(a, b)
        toward_b: Vec3 = ((b[0] - a[0]) / r, (b[1] - a[1]) / r, (b[2] - a[2]) / r)
        sa = keep_clear(scale(toward_b, 0.2), [nb(2, sub(b, a))], CLEAR)
        sb = keep_clear(scale(toward_b, -0.2), [nb(1, sub(a, b))], CLEAR)
        a, b = add(a, sa), add(b, sb)
        assert math.dist(a, b) >= CLEAR - 1e-9
    assert math.dist(a, b) == pytest.approx(CLEAR, abs=1e-3)


def test_swarm_step_applies_it_after_the_forces() -> None:
    # A neighbour 1.1 m ahead flying away at 0.5 m/loop: alignment carries me after it at the
    # loop distance, which the clearance cuts to (1.1 - 1.0) / 2.
    ahead = [nb(1, (1.1, 0.0, 0.0), (0.5, 0.0, 0.0))]
    on = swarm_step((0, 0, 5), (0, 0, 0), ahead, None, None, (5, 5), SwarmParams())
    assert on.velocity[0] == pytest.approx((1.1 - CLEAR) / 2)
    off_params = SwarmParams(separation=SeparationParams(clearance_m=0.0))
    off = swarm_step((0, 0, 5), (0, 0, 0), ahead, None, None, (5, 5), off_params)
    assert off.velocity[0] == pytest.approx(off_params.loop_distance_m)


def test_the_clearance_must_lie_below_the_safety_distance() -> None:
    with pytest.raises(ValueError, match="clearance_m"):
        SeparationParams(clearance_m=1.6)
    with pytest.raises(ValueError, match="clearance_m"):
        SeparationParams(clearance_m=-0.1)


# ----------------------------------------------------------------------------- the altitude band


def _flown(step: Vec3, z: float, band: tuple[float, float]) -> Vec3:
    """What the step flies once the altitude is saturated (``flocking.swarm_step``)."""
    tz = min(max(z + step[2], band[0]), band[1])
    return (step[0], step[1], tz - z)


def _closing(step: Vec3, offset: Vec3) -> float:
    return sum(s * o for s, o in zip(step, offset, strict=True)) / math.hypot(*offset)


def test_a_uav_at_the_ceiling_does_not_close_on_a_neighbour_below() -> None:
    # 1000 UAVs in 3D (nav_3d_5, seed 5): a UAV at the 10 m ceiling kept clear of one 0.4 m
    # below by climbing, the ceiling took the climb away, and the pair closed to 0.64 m.
    below: Vec3 = (0.6, 0.0, -0.4)
    band, z = (2.0, 10.0), 10.0
    step: Vec3 = (0.2, 0.05, 0.0)
    blind = _flown(keep_clear(step, [nb(1, below)], CLEAR), z, band)
    assert _closing(blind, below) > 0.05  # without the band: closes
    out = keep_clear(step, [nb(1, below)], CLEAR, (band[0] - z, band[1] - z))
    assert out[2] <= 0.0 and _flown(out, z, band) == out
    assert _closing(out, below) <= 1e-12
    assert out[1] == pytest.approx(0.05) and abs(out[0]) < 1e-12  # it slides along the ceiling
    # A step up into the ceiling counts as no climb: it does not buy closing either.
    up = keep_clear((0.2, 0.0, 0.3), [nb(1, below)], CLEAR, (band[0] - z, band[1] - z))
    assert _closing(_flown(up, z, band), below) <= 1e-12


def test_a_step_the_band_does_not_bind_is_returned_as_it_came() -> None:
    # Nothing to keep clear of: the step goes on as given, the saturation after clamps it.
    far = [nb(1, (5.0, 0.0, 0.0))]
    assert keep_clear((0.2, 0.0, 0.4), far, CLEAR, (-8.0, 0.0)) == (0.2, 0.0, 0.4)


@given(
    st.tuples(*[st.floats(-0.5, 0.5)] * 3),
    st.lists(st.tuples(*[st.floats(-3.0, 3.0)] * 3), max_size=8),
    st.floats(0.0, 1.0),
    st.floats(-0.3, 0.3),
)
@settings(max_examples=400, deadline=None)
def test_within_a_band_the_step_as_flown_keeps_every_share(
    step: Vec3, offsets: list[Vec3], depth: float, below_ceiling: float
) -> None:
    # A UAV at or near either limit of its band (a planar world's band has no width).
    z = 10.0 - max(below_ceiling, 0.0)
    band = (10.0 - depth, 10.0) if below_ceiling >= 0 else (10.0, 10.0)
    z = min(max(z, band[0]), band[1])
    nbs = [nb(i, o) for i, o in enumerate(offsets)]
    out = keep_clear(step, nbs, CLEAR, (band[0] - z, band[1] - z))
    assert_keeps_every_share(step, _flown(out, z, band), nbs, 1e-9)


# (braking, lag): kinematic; multirotor (1 m/s^2, 0.25 s at 10 Hz); no lag; a hard brake.
BRAKING = st.sampled_from([(0.0, 0.0), (50.0, 2.5), (50.0, 0.0), (2.5, 1.0)])


@given(
    st.lists(
        st.tuples(
            st.tuples(*[st.floats(-0.5, 0.5)] * 3),
            st.lists(
                st.tuples(
                    st.tuples(*[st.floats(-2.0, 2.0)] * 3), st.tuples(*[st.floats(-0.4, 0.4)] * 3)
                ),
                max_size=6,
            ),
            st.tuples(st.floats(-1.0, 0.2), st.floats(-0.2, 1.0)),
        ),
        min_size=1,
        max_size=5,
    ),
    BRAKING,
)
@settings(max_examples=300, deadline=None)
def test_the_scalar_the_kernel_and_the_rows_give_the_same_bits(
    uavs: list[tuple[Vec3, list[tuple[Vec3, Vec3]], tuple[float, float]]],
    braking: tuple[float, float],
) -> None:
    brake, lag = braking
    owner = [i for i, (_, nbs, _) in enumerate(uavs) for _ in nbs]
    pairs = [p for _, nbs, _ in uavs for p in nbs]
    rows = NeighbourRows(
        np.array(owner, dtype=np.int64),
        np.array([k for _, nbs, _ in uavs for k in range(len(nbs))], dtype=np.int64),
        np.array([o for o, _ in pairs], dtype=float).reshape(-1, 3),
        np.array([v for _, v in pairs], dtype=float).reshape(-1, 3),
        np.zeros(len(pairs), dtype=bool),
        len(uavs),
    )
    step_rows = np.array([s for s, *_ in uavs], dtype=float)
    rise = (np.array([b[0] for *_, b in uavs]), np.array([b[1] for *_, b in uavs]))
    r = np.sqrt((rows.offset * rows.offset).sum(axis=1)) if pairs else np.zeros(0)
    batched = keep_clear_rows(step_rows, rows, r, CLEAR, rise, brake, lag)
    for i, (step, nbs, band) in enumerate(uavs):
        listed = [nb(k, o, v) for k, (o, v) in enumerate(nbs)]
        scalar = keep_clear(step, listed, CLEAR, band, brake, lag)
        off = [x for o, _ in nbs for x in o]
        vel = [x for _, v in nbs for x in v]
        kernel = nk.keep_clear(*step, 0, len(nbs), off, vel, CLEAR, brake, lag, *band)
        assert np.array(scalar).tobytes() == np.array(kernel).tobytes()
        assert np.array(scalar).tobytes() == batched[i].tobytes(), (scalar, batched[i])
