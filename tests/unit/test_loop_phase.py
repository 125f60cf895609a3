"""A realtime UAV's step phase and the frozen heap: what keeps 20 processes on 2 cores from
all wanting a core at the same instant (tests/integration/test_radio_runtime.py measures it)."""

from __future__ import annotations

import gc

import pytest

from swarmnet.runtime.proc import freeze_heap
from swarmnet.runtime.timing import step_phase_s


@pytest.mark.parametrize("uavs", [2, 5, 20, 64, 500])
def test_step_phases_stay_in_the_first_half_period_and_never_shorten_the_window(
    uavs: int,
) -> None:
    dt, window = 0.1, 0.03
    phases = [step_phase_s(window, dt, k) for k in range(uavs)]
    assert phases[0] == window
    assert all(window <= p < dt / 2 for p in phases)
    assert len(set(phases)) == uavs


@pytest.mark.parametrize("uavs", [5, 20, 64])
def test_step_phases_are_spread_evenly(uavs: int) -> None:
    """No sub-interval of the spread holds many more steps than its share."""
    dt, window = 0.1, 0.03
    spread = dt / 2 - window
    phases = sorted(step_phase_s(window, dt, k) for k in range(uavs))
    gaps = [b - a for a, b in zip([window, *phases], [*phases, dt / 2], strict=True)]
    # Golden-ratio points: the largest gap is under 3 times the mean gap (a lumped rule,
    # say every UAV at the window's end, would leave one gap of the whole spread).
    assert max(gaps) < 3 * spread / uavs


def test_a_window_of_half_the_period_or_more_leaves_no_spread() -> None:
    assert {step_phase_s(0.03, 0.02, k) for k in range(20)} == {0.01}
    assert step_phase_s(0.05, 0.1, 7) == 0.05


def test_freeze_heap_takes_what_exists_out_of_the_collector() -> None:
    before = gc.get_freeze_count()
    kept = [[k] for k in range(1000)]
    try:
        freeze_heap()
        assert gc.get_freeze_count() >= before + len(kept)
    finally:
        gc.unfreeze()
