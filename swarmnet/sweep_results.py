"""``results.csv`` and ``summary.json`` of a sweep: rows kept across resumes, and their summary.

``ResultsFile`` appends one synced row per finished cell and reads the complete rows back on
resume; ``summarize`` turns the rows of a grid into ``summary.json`` (runs, success, failing
cells, time to goal by size). The grid and the flying of one cell are ``swarmnet.sweep``'s.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from swarmnet.errors import ConfigError
from swarmnet.sweep import COLUMNS, Cell, SweepSpec


class ResultsFile:
    """``results.csv``: read back on resume, one row appended (and synced) per finished cell."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.rows: dict[tuple[str, ...], dict[str, str]] = {}
        if path.exists():
            self._read()
        self._rewrite()

    def _read(self) -> None:
        with self.path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if reader.fieldnames is None or list(reader.fieldnames) != list(COLUMNS):
                raise ConfigError(
                    f"--out: {self.path} is not a results file of this version of swarm sweep"
                )
            for row in reader:
                # A row cut short by an interrupt mid-write has missing fields: drop it, the
                # cell runs again.
                if None in row.values() or row.get("wall_s", "") == "":
                    continue
                self.rows[_row_key(row)] = row

    def settle(self) -> None:
        """After an interrupt: the file made to hold exactly the rows recorded. A Ctrl-C can
        land inside ``append``, with the row recorded and its line torn or not yet written;
        ``summary.json`` (made from the rows) then counted a cell ``results.csv`` did not
        hold (3 runs in the summary, 2 rows in the file)."""
        self._rewrite()

    def _rewrite(self) -> None:
        """Write the header and the complete rows (drops a torn last line of an interrupt)."""
        tmp = self.path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(self.rows.values())
        os.replace(tmp, self.path)

    def done(self, cell: Cell) -> bool:
        """True if ``cell`` already has a row (a resumed sweep skips it)."""
        return cell.key() in self.rows

    def append(self, cell: Cell, row: dict[str, str]) -> None:
        """Record ``row`` (from ``run_cell``) as the result of ``cell``."""
        self.rows[cell.key()] = row
        with self.path.open("a", newline="", encoding="utf-8") as f:
            csv.DictWriter(f, fieldnames=COLUMNS).writerow(row)
            f.flush()
            os.fsync(f.fileno())


def summarize(
    spec: SweepSpec, grid: Sequence[Cell], rows: Iterable[dict[str, str]]
) -> dict[str, Any]:
    """``summary.json``: runs, success rate, failing cells, and time to goal by size.

    ``time_to_goal_vs_smallest`` compares each successful run's ``all_reached_at_s`` with the
    smallest size's in the same layout, seed and fidelity (issue 12's "within 2x").
    """
    wanted = {c.key() for c in grid}
    done = [r for r in rows if _row_key(r) in wanted]
    succeeded = [r for r in done if r["success"] == "true"]
    failing = [
        {
            **{k: _parse(r[k]) for k in ("uavs", "layout_seed", "seed", "fidelity")},
            "reason": _failure(r),
        }
        for r in done
        if r["success"] != "true"
    ]
    by_size: dict[str, Any] = {}
    for n in sorted({r["uavs"] for r in done}, key=lambda v: (len(v), v)):
        mine = [r for r in done if r["uavs"] == n]
        times = sorted(float(r["all_reached_at_s"]) for r in mine if r["success"] == "true")
        by_size[n] = {
            "runs": len(mine),
            "success_rate": sum(r["success"] == "true" for r in mine) / len(mine),
            "all_reached_at_s": _spread(times),
        }
    return {
        "scenario": spec.name,
        "overrides": list(spec.overrides),
        "cells": len(grid),
        "runs": len(done),
        "complete": len(done) == len(grid),
        "succeeded": len(succeeded),
        "success_rate": len(succeeded) / len(done) if done else None,
        "collisions": sum(int(r["collisions"] or 0) for r in done),
        "obstacle_penetrations": sum(int(r["obstacle_penetrations"] or 0) for r in done),
        "failing": failing,
        "by_size": by_size,
        "time_to_goal_vs_smallest": _time_ratios(done),
    }


def _time_ratios(rows: Sequence[dict[str, str]]) -> dict[str, Any] | None:
    sizes = sorted({int(r["uavs"]) for r in rows if r["uavs"]})
    if len(sizes) < 2:
        return None
    smallest = sizes[0]
    base = {
        (r["layout_seed"], r["seed"], r["fidelity"]): float(r["all_reached_at_s"])
        for r in rows
        if r["uavs"] == str(smallest) and r["success"] == "true"
    }
    ratios = []
    for r in rows:
        ref = base.get((r["layout_seed"], r["seed"], r["fidelity"]))
        if r["success"] == "true" and ref and r["uavs"] != str(smallest):
            ratios.append((float(r["all_reached_at_s"]) / ref, r))
    over = [
        {"uavs": int(r["uavs"]), "layout_seed": _parse(r["layout_seed"]), "ratio": round(q, 3)}
        for q, r in ratios
        if q > 2.0
    ]
    return {
        "reference_uavs": smallest,
        "compared": len(ratios),
        "max_ratio": round(max(q for q, _ in ratios), 3) if ratios else None,
        "over_2x": over,
    }


def _spread(values: Sequence[float]) -> dict[str, float] | None:
    if not values:
        return None
    mid = len(values) // 2
    median = values[mid] if len(values) % 2 else (values[mid - 1] + values[mid]) / 2
    return {"min": values[0], "median": round(median, 3), "max": values[-1]}


def _failure(row: dict[str, str]) -> str:
    if row["error"]:
        return row["error"]
    reasons = []
    if row["collisions"] not in ("", "0"):
        reasons.append(f"{row['collisions']} collision(s)")
    if row["obstacle_penetrations"] not in ("", "0"):
        reasons.append(f"{row['obstacle_penetrations']} penetration(s)")
    if row["all_reached_at_s"] == "":
        reasons.append(f"{row['goal_reached'] or 0}/{row['uavs']} at the goal")
    return ", ".join(reasons) or "failed"


def _row_key(row: dict[str, str]) -> tuple[str, ...]:
    return (row["uavs"], row["layout_seed"], row["seed"], row["fidelity"])


def _parse(text: str) -> int | str | None:
    if text == "":
        return None
    try:
        return int(text)
    except ValueError:
        return text
