"""``swarmnet.sweep`` without flying: lists and ranges, the grid, the summary."""

from __future__ import annotations

import pytest

from swarmnet.errors import ConfigError
from swarmnet.sweep import COLUMNS, Cell, SweepSpec, cells, parse_int_list
from swarmnet.sweep_results import summarize


def test_lists_and_ranges() -> None:
    assert parse_int_list("--uavs", "9,15,30") == (9, 15, 30)
    assert parse_int_list("--layouts", "1-3,7,2") == (1, 2, 3, 7)
    assert parse_int_list("--seeds", " 4 ") == (4,)


@pytest.mark.parametrize("text", ["", "9,", "3-1", "a-b", "1-2-3", "1.5", "-1"])
def test_a_bad_list_names_the_argument(text: str) -> None:
    with pytest.raises(ConfigError, match="^--layouts: "):
        parse_int_list("--layouts", text)


def test_the_grid_is_layout_major_and_fills_in_the_scenarios_own_values() -> None:
    spec = SweepSpec("w", "", uavs=(9, 30), layouts=(1, 2))
    grid = cells(spec, Cell(9, 7, 3, "kinematic"))
    assert [(c.layout_seed, c.uavs) for c in grid] == [(1, 9), (1, 30), (2, 9), (2, 30)]
    assert {(c.seed, c.fidelity) for c in grid} == {(3, "kinematic")}


def _row(uavs: int, layout: int, ok: bool, at: float | None) -> dict[str, str]:
    row = dict.fromkeys(COLUMNS, "")
    row.update(
        uavs=str(uavs), layout_seed=str(layout), seed="1", fidelity="kinematic",
        success="true" if ok else "false", collisions="0", obstacle_penetrations="0",
        goal_reached=str(uavs if at else 0), all_reached_at_s="" if at is None else str(at),
    )  # fmt: skip
    return row


def test_summary_rates_failures_and_time_against_the_smallest_size() -> None:
    spec = SweepSpec("w", "", uavs=(9, 30), layouts=(1, 2))
    grid = cells(spec, Cell(9, 7, 1, "kinematic"))
    rows = [_row(9, 1, True, 40.0), _row(30, 1, True, 90.0), _row(9, 2, True, 45.0)]
    rows.append(_row(30, 2, False, None))
    s = summarize(spec, grid, rows)
    assert s["runs"] == 4 and s["complete"] and s["success_rate"] == 0.75
    assert s["failing"] == [
        {"uavs": 30, "layout_seed": 2, "seed": 1, "fidelity": "kinematic",
         "reason": "0/30 at the goal"}
    ]  # fmt: skip
    assert s["by_size"]["30"]["success_rate"] == 0.5
    ratio = s["time_to_goal_vs_smallest"]
    assert ratio["max_ratio"] == 2.25 and ratio["over_2x"][0]["layout_seed"] == 1
    partial = summarize(spec, grid, rows[:2])
    assert partial["runs"] == 2 and not partial["complete"]
