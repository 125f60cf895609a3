"""The shared parameter checks and the one coercer (``swarmnet.core.validate``)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import pytest

from swarmnet.core.validate import (
    coerce,
    finite,
    non_negative,
    one_of,
    positive,
    positive_or_inf,
    unit_interval,
)


@pytest.mark.parametrize(
    ("check", "value", "message"),
    [
        (positive, 0.0, "x: must be a finite number > 0, got 0.0"),
        (positive, math.inf, "x: must be a finite number > 0, got inf"),
        (positive, math.nan, "x: must be a finite number > 0, got nan"),
        (positive, True, "x: must be a finite number > 0, got True"),
        (positive_or_inf, -1.0, "x: must be > 0, got -1.0"),
        (positive_or_inf, math.nan, "x: must be > 0, got nan"),
        (non_negative, -0.5, "x: must be a finite number >= 0, got -0.5"),
        (non_negative, math.inf, "x: must be a finite number >= 0, got inf"),
        (finite, math.inf, "x: must be finite, got inf"),
        (unit_interval, 1.5, "x: must be in [0, 1], got 1.5"),
        (unit_interval, math.nan, "x: must be in [0, 1], got nan"),
    ],
)
def test_checks_reject_with_the_name_and_the_value(
    check: Callable[[str, float], None], value: float, message: str
) -> None:
    with pytest.raises(ValueError) as err:
        check("x", value)
    assert str(err.value) == message


def test_checks_accept_good_values() -> None:
    positive("x", 1)
    positive_or_inf("x", math.inf)
    non_negative("x", 0.0)
    finite("x", -3.0)
    unit_interval("x", 1.0)
    one_of("x", "a", ("a", "b"))
    with pytest.raises(ValueError, match=r"^x: must be one of a, b, got 'c'$"):
        one_of("x", "c", ("a", "b"))


@dataclass(frozen=True)
class _Section:
    v: float = 0.0


@pytest.mark.parametrize(
    ("hint", "value", "expected"),
    [
        (float, 2, 2.0),
        (int, 3, 3),
        (bool, False, False),
        (str, "a", "a"),
        (tuple[float, ...], [1, 2.5], (1.0, 2.5)),
        (tuple[float, ...], (1,), (1.0,)),
        (tuple[float, float], [1, 2], (1.0, 2.0)),
        (float | None, None, None),
    ],
)
def test_coerce_converts(hint: object, value: object, expected: object) -> None:
    result = coerce(value, hint, "k")
    assert result == expected and type(result) is type(expected)


@pytest.mark.parametrize(
    ("hint", "value", "message"),
    [
        (float, True, "k: must be a number, got True"),
        (float, "1", "k: must be a number, got '1'"),
        (int, 1.0, "k: must be an integer, got 1.0"),
        (bool, 1, "k: must be true or false, got 1"),
        (str, 1, "k: must be a string, got 1"),
        (tuple[float, ...], 1.0, "k: must be an array, got 1.0"),
        (tuple[float, ...], [1.0, "x"], "k[1]: must be a number, got 'x'"),
        (tuple[float, float], [1.0], "k: must have 2 entries, got [1.0]"),
        (_Section, {"v": 1.0}, "k: must be a table, got {'v': 1.0}"),
    ],
)
def test_coerce_rejects_naming_the_path(hint: object, value: object, message: str) -> None:
    with pytest.raises(ValueError) as err:
        coerce(value, hint, "k")
    assert str(err.value) == message


def _build(cls: type, table: object, path: str) -> object:
    assert isinstance(table, dict) and path == "s"
    return cls(**table)


def test_coerce_builds_sections_with_the_callback() -> None:
    built = coerce({"v": 2}, _Section, "s", build=_build)
    assert built == _Section(v=2)
    section = _Section(v=1.0)
    assert coerce(section, _Section, "s") is section  # an instance is taken as is
