"""The simulator's batched odometry is every UAV's own ``OdometrySensor``, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from swarmnet.core.odometry import OdometrySensor
from swarmnet.core.params import OdometryParams
from swarmnet.sim import odometry
from swarmnet.sim.odometry import BLOCK, BatchOdometry


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("twin", [True, False])
def test_batch_odometry_is_each_sensor(twin: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    if not twin:  # the fallback through random.gauss gives the same numbers
        monkeypatch.setattr(odometry, "_twin_holds", lambda: False)
    params = OdometryParams(position_sigma_m=0.3, velocity_sigma_mps=0.05)
    ids = [3, 1, 17, 250, 4]
    batch = BatchOdometry(ids, params, 11, 0.1)
    assert (batch._streams is not None) == twin
    sensors = [OdometrySensor(uid, params, 11, 0.1) for uid in ids]
    rng = np.random.default_rng(0)
    for k in range(2 * BLOCK + 7):  # across refills
        pos, vel = rng.normal(size=(len(ids), 3)), rng.normal(size=(len(ids), 3))
        got_p, got_v = batch.measure(pos, vel)
        want = [
            s.measure(0.1 * k, tuple(p), tuple(v))  # type: ignore[arg-type]
            for s, p, v in zip(sensors, pos.tolist(), vel.tolist(), strict=True)
        ]
        assert same_bits(got_p, np.array([o.position for o in want])), k
        assert same_bits(got_v, np.array([o.velocity for o in want])), k
        assert same_bits(batch.bias, np.array([s.bias for s in sensors])), k


def test_the_twin_check_can_fail(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Box-Muller rounded differently (here numpy's log) is caught by the probe."""
    assert odometry._twin_holds()
    real = odometry._gauss_block

    def off(streams, carry, pairs):  # type: ignore[no-untyped-def]
        out = real(streams, carry, pairs)
        out[:, 5] = np.nextafter(out[:, 5], np.inf)
        return out

    monkeypatch.setattr(odometry, "_gauss_block", off)
    assert not odometry._twin_holds()
