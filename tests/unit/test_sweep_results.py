"""``results.csv`` stays the record of what ``summary.json`` counts, even when a Ctrl-C
lands in the middle of writing a row."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from swarmnet.sweep import COLUMNS, Cell
from swarmnet.sweep_results import ResultsFile


def _row(cell: Cell) -> dict[str, str]:
    row = dict.fromkeys(COLUMNS, "1")
    row.update(uavs=str(cell.uavs), layout_seed="", seed=str(cell.seed), fidelity=cell.fidelity)
    return row


def _complete_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        return [r for r in csv.DictReader(f) if None not in r.values()]


def test_a_row_torn_by_an_interrupt_is_settled_into_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    results = ResultsFile(tmp_path / "results.csv")
    first, second = Cell(3, None, 1, "kinematic"), Cell(4, None, 1, "kinematic")
    results.append(first, _row(first))

    def torn(self: csv.DictWriter, row: dict[str, str]) -> None:
        self.writer.writerow(list(row.values())[:3])  # a line cut short, then Ctrl-C
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(csv.DictWriter, "writerow", torn)
        with pytest.raises(KeyboardInterrupt):
            results.append(second, _row(second))
    assert len(_complete_rows(results.path)) == 1 < len(results.rows)  # what went wrong
    results.settle()
    on_disk = _complete_rows(results.path)
    assert on_disk == list(results.rows.values()) and len(on_disk) == 2
    assert ResultsFile(results.path).rows == results.rows  # and a resume reads them back
