"""``float_text.reprs`` writes every float as ``repr`` does, through orjson or not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.record import float_text
from swarmnet.record.float_text import HIGH, LOW, reprs


def _expected(values: np.ndarray) -> list[str]:
    return [repr(x) for x in np.asarray(values, np.float64).ravel().tolist()]


def test_orjson_is_used_here() -> None:
    """The project's environment has orjson (pyproject), so the fast path is what runs."""
    assert float_text.fast()


def _samples(rng: np.random.Generator, n: int) -> np.ndarray:
    sign = rng.choice([-1.0, 1.0], n)
    return np.concatenate(
        [
            sign * 10.0 ** rng.uniform(-6, 18, n),  # every magnitude, across both ends
            np.round(rng.uniform(-1000, 1000, n), int(rng.integers(0, 7))),  # short decimals
            rng.normal(0.0, 30.0, n),  # positions and velocities of a flight
            rng.integers(0, 2**63, n, dtype=np.int64).view(np.float64),  # any bit pattern
        ]
    )


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_floats_are_written_as_repr_writes_them(seed: int) -> None:
    values = _samples(np.random.default_rng(seed), 25_000)
    assert reprs(values) == _expected(values)


def _around(x: float, steps: int = 64) -> np.ndarray:
    """``steps`` floats each side of ``x`` and ``x`` itself."""
    below, above, out = x, x, [x]
    for _ in range(steps):
        below, above = np.nextafter(below, -np.inf), np.nextafter(above, np.inf)
        out += [below, above]
    return np.array(out)


@pytest.mark.parametrize(
    "edge", [LOW, HIGH, 1e-4, 1e16, 0.0, 2.0**-10, 2.0**49, 2.0**52, 1.0, 0.1, 5e-324]
)
def test_the_floats_next_to_each_edge(edge: float) -> None:
    """The fast path's range ends, repr's change of layout, zero and powers of two (where
    the shortest digits' interval is lopsided), each side and signed."""
    values = np.concatenate([_around(edge), -_around(edge)])
    assert reprs(values) == _expected(values)


def test_non_finite_and_outliers_take_repr() -> None:
    values = np.array([np.nan, np.inf, -np.inf, 1e-5, -9.99e-5, 1e20, 5e-324, -0.0, 0.0])
    assert reprs(values) == ["nan", "inf", "-inf", "1e-05", "-9.99e-05", "1e+20", "5e-324",
                             "-0.0", "0.0"]  # fmt: skip


def test_any_shape_and_layout() -> None:
    grid = np.arange(36, dtype=np.float64).reshape(4, 9) / 7.0
    assert reprs(grid[:, 3:9]) == _expected(grid[:, 3:9])  # a strided slice, in C order
    assert reprs(grid.T) == _expected(grid.T)
    assert reprs(np.zeros(0)) == []
    assert reprs(np.arange(5, dtype=np.int64)) == ["0.0", "1.0", "2.0", "3.0", "4.0"]


def test_without_orjson_the_same_text(monkeypatch: pytest.MonkeyPatch) -> None:
    values = _samples(np.random.default_rng(4), 2_000)
    fast = reprs(values)
    monkeypatch.setattr(float_text, "_DUMPS", None)
    assert not float_text.fast()
    assert reprs(values) == fast == _expected(values)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=40))
def test_any_list_of_floats(values: list[float]) -> None:
    array = np.array(values, np.float64)
    assert reprs(array) == _expected(array)
