"""``NearPairs`` holds every pair within range while the swarm moves, and is reused."""

from __future__ import annotations

import numpy as np

from swarmnet.radio.near_pairs import NearPairs


def within(pos: np.ndarray, range_m: float) -> set[tuple[int, int]]:
    """Every (sender, receiver) pair i != j within ``range_m``, the radio's distance form."""
    d = np.zeros((len(pos), len(pos)))
    for axis in range(3):
        dx = pos[:, None, axis] - pos[None, :, axis]
        d += dx * dx
    d = np.sqrt(d)
    np.fill_diagonal(d, np.inf)
    f, r = np.nonzero(d <= range_m)
    return set(zip(f.tolist(), r.tolist(), strict=True))


def test_every_pair_in_range_is_a_candidate_over_a_random_walk() -> None:
    rng = np.random.default_rng(5)
    n, range_m = 300, 10.0
    pos = rng.uniform(-40.0, 40.0, (n, 3))
    pos[:, 2] = rng.uniform(2.0, 10.0, n)
    near = NearPairs()
    steps = 40
    for _ in range(steps):
        fi, rj = near.pairs(pos, range_m)
        got = set(zip(fi.tolist(), rj.tolist(), strict=True))
        assert within(pos, range_m) <= got
        assert len(got) == len(fi)  # each pair once
        assert not (fi == rj).any()
        key = rj * n + fi
        assert (key[1:] > key[:-1]).all()  # receiver-major, senders ascending
        pos = pos + rng.uniform(-0.1, 0.1, pos.shape)  # up to 0.17 m a step
    assert 1 < near.builds < steps / 2  # rebuilt when needed, reused in between


def test_a_list_is_rebuilt_for_a_new_range_or_a_position_not_finite() -> None:
    rng = np.random.default_rng(1)
    pos = rng.uniform(-20.0, 20.0, (100, 3))
    near = NearPairs()
    near.pairs(pos, 5.0)
    near.pairs(pos, 5.0)
    assert near.builds == 1
    fi, rj = near.pairs(pos, 12.0)
    assert near.builds == 2
    assert within(pos, 12.0) <= set(zip(fi.tolist(), rj.tolist(), strict=True))
    gone = pos.copy()
    gone[7] = np.nan
    fi, rj = near.pairs(gone, 12.0)
    assert near.builds == 3
    assert not ((fi == 7) | (rj == 7)).any()  # a NaN position pairs with nobody
    fi, rj = near.pairs(pos, 12.0)  # back: NaN at the build, so built again
    assert near.builds == 4
    assert within(pos, 12.0) <= set(zip(fi.tolist(), rj.tolist(), strict=True))
