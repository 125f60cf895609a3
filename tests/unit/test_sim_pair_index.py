"""The neighbour tables' dense key maps find what binary search finds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.sim import pair_index, simulate
from swarmnet.sim.pair_index import PairIndex, ProgressIndex

ROOT = Path(__file__).resolve().parents[2]


def test_dense_and_binary_search_find_the_same_rows() -> None:
    rng = np.random.default_rng(2)
    pairs = 60 * 60
    dense, binary = PairIndex(pairs, dense=True), PairIndex(pairs, dense=False)
    assert dense.dense and not binary.dense
    found = 0
    for _ in range(30):
        table = np.unique(rng.choice(pairs, rng.integers(0, 900), replace=False))
        keys = np.unique(rng.choice(pairs, rng.integers(1, 900), replace=False))
        at_d, known_d = dense.find(table, keys)
        at_b, known_b = binary.find(table, keys)
        np.testing.assert_array_equal(known_d, known_b)
        np.testing.assert_array_equal(at_d, at_b)
        np.testing.assert_array_equal(known_d, np.isin(keys, table))
        np.testing.assert_array_equal(table[at_d[known_d]], keys[known_d])
        found += int(known_d.sum())
    assert found > 0


def test_progress_records_are_numbered_alike_and_kept() -> None:
    rng = np.random.default_rng(4)
    pairs = 40 * 40
    dense, binary = ProgressIndex(pairs, dense=True), ProgressIndex(pairs, dense=False)
    first_seen: dict[int, int] = {}
    for _ in range(25):
        keys = np.unique(rng.choice(pairs, rng.integers(1, 300), replace=False))
        rec_d, new_d = dense.records(keys)
        rec_b, new_b = binary.records(keys)
        np.testing.assert_array_equal(rec_d, rec_b)
        np.testing.assert_array_equal(new_d, new_b)
        for k, r, new in zip(keys.tolist(), rec_d.tolist(), new_d.tolist(), strict=True):
            assert new == (k not in first_seen)
            assert first_seen.setdefault(k, r) == r  # a key keeps its record
    assert dense.size == binary.size == len(first_seen)


@pytest.mark.parametrize("overrides", [[], ["radio.loss.iid_p=0.3", "radio.delay.base_s=0.25"]])
def test_a_run_is_the_same_with_binary_search(
    overrides: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = ROOT / "worlds" / "forest9_3d.toml"
    more = ["groups.0.spread_m=12", "forest.clear_m=20", "radio.range_m=15", *overrides]
    scenario = load_scenario(path, uavs=60, duration_s=6.0, overrides=more)
    dense = simulate(scenario)
    monkeypatch.setattr(pair_index, "DENSE_MAX_PAIRS", 0)
    binary = simulate(scenario)
    assert binary.metrics == dense.metrics
    assert binary.events == dense.events
    kinds = {e["kind"] for e in dense.events}
    assert "joined" in kinds
    assert "lost" in kinds or not overrides  # through the lossy radio entries came and went
