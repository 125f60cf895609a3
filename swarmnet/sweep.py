"""Parameter sweeps: one scenario flown for every combination of sizes, layouts and seeds.

A sweep is a ``SweepSpec`` (the scenario, its overrides, and the axes) expanded into
``Cell``s; ``run_cell`` flies one cell in whatever process it is sent to (a local worker or a
Dask worker: it takes the scenario's text, not a path, so a remote worker needs no copy of
the file) and returns its row of ``results.csv``. ``ResultsFile`` appends rows as they come
and reads them back on resume; ``summarize`` turns rows into ``summary.json``. Running the
cells (processes, a cluster, progress, interrupts) is the CLI's job (``cli/sweep_cmd.py``).
"""

from __future__ import annotations

import csv
import math
import os
import tempfile
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarmnet.config import load_scenario
from swarmnet.errors import ConfigError
from swarmnet.scenario import Scenario

COLUMNS = (
    "uavs",
    "layout_seed",
    "seed",
    "fidelity",
    "success",
    "collisions",
    "obstacle_penetrations",
    "goal_reached",
    "all_reached_at_s",
    "longest_stall_s",
    "min_pair_distance_m",
    "min_obstacle_distance_m",
    "duration_s",
    "wall_s",
    "trajectory_sha256",
    "error",
)
"""Columns of ``results.csv``, one row per run. Empty cells mean ``null``."""

DENSITY_CLEAR_FACTOR = 1.6
"""``--keep-density``: ``forest.clear_m`` = this times the spread (benchmarks/bench_sim.py),
so the spawn box (centre +- spread) stays clear of trees."""

_MAX_CELLS = 100_000


@dataclass(frozen=True)
class SweepSpec:
    """What to fly: the scenario (its name and TOML text), its overrides and the axes.

    An empty axis means "the scenario's own value" (and, for ``uavs`` and ``layouts``, that
    the scenario is not changed along it at all).
    """

    name: str
    text: str
    overrides: tuple[str, ...] = ()
    uavs: tuple[int, ...] = ()
    layouts: tuple[int, ...] = ()
    seeds: tuple[int, ...] = ()
    fidelities: tuple[str, ...] = ()
    duration_s: float | None = None
    keep_density: bool = False

    def identity(self) -> dict[str, Any]:
        """What every cell's result depends on besides its own coordinates (for resume)."""
        return {
            "scenario": self.name,
            "text": self.text,
            "overrides": list(self.overrides),
            "duration_s": self.duration_s,
            "keep_density": self.keep_density,
        }


@dataclass(frozen=True, order=True)
class Cell:
    """One run of a sweep, at concrete coordinates (``layout_seed`` None: no forest)."""

    uavs: int
    layout_seed: int | None
    seed: int
    fidelity: str

    def key(self) -> tuple[str, str, str, str]:
        """The cell as it appears in ``results.csv``."""
        return (
            str(self.uavs),
            _cell_text(self.layout_seed),
            str(self.seed),
            self.fidelity,
        )

    def describe(self) -> str:
        """One line for progress output: ``10 UAVs layout 2 seed 1 multirotor``."""
        layout = "" if self.layout_seed is None else f" layout {self.layout_seed}"
        return f"{self.uavs} UAVs{layout} seed {self.seed} {self.fidelity}"


def parse_int_list(argument: str, text: str, *, lo: int = 0) -> tuple[int, ...]:
    """``"9,15,30"``, ``"1-40"`` or a mix (``"1-3,7"``) -> sorted distinct ints.

    A bad list is a ``ConfigError`` naming ``argument`` and the bad part.
    """
    values: set[int] = set()
    for part in text.split(","):
        item = part.strip()
        try:
            if "-" in item[1:]:
                a, b = item.split("-", 1) if not item.startswith("-") else ("", item)
                first, last = int(a), int(b)
                if last < first:
                    raise ConfigError(f"{argument}: range {item!r} runs backwards")
                if last - first >= _MAX_CELLS:
                    raise ConfigError(f"{argument}: range {item!r} is too long")
                values.update(range(first, last + 1))
            else:
                values.add(int(item))
        except ValueError:
            raise ConfigError(
                f"{argument}: expected a list like 9,15,30 or a range like 1-40, got {text!r}"
            ) from None
    if bad := sorted(v for v in values if v < lo):
        raise ConfigError(f"{argument}: values must be >= {lo}, got {bad[0]} in {text!r}")
    return tuple(sorted(values))


def own_cell(scenario: Scenario) -> Cell:
    """The scenario's own coordinates: the defaults of the axes a sweep leaves out."""
    forest = scenario.raw.get("forest")
    layout = int(forest.get("layout_seed", 0)) if isinstance(forest, dict) else None
    return Cell(len(scenario.uav_ids), layout, scenario.seed, scenario.fidelity)


def cells(spec: SweepSpec, own: Cell) -> list[Cell]:
    """Every combination, in a fixed order: layouts, then seeds, fidelities, sizes (so a
    sweep stopped half-way has every size of the layouts it did, to compare)."""
    grid = [
        Cell(n, layout, seed, fidelity)
        for layout in spec.layouts or (own.layout_seed,)
        for seed in spec.seeds or (own.seed,)
        for fidelity in spec.fidelities or (own.fidelity,)
        for n in spec.uavs or (own.uavs,)
    ]
    if len(grid) > _MAX_CELLS:
        raise ConfigError(f"sweep: {len(grid)} cells, more than {_MAX_CELLS}")
    return grid


def cell_scenario(spec: SweepSpec, cell: Cell, path: Path) -> Scenario:
    """The scenario of ``cell``, from the spec's text saved at ``path``.

    ``--layouts`` needs a ``[forest]``; ``--uavs`` a single group (``load_scenario`` says so).
    With ``keep_density``, a size other than the scenario's own grows the spawn spread as
    sqrt(N / N0) and keeps the forest clear round it (``DENSITY_CLEAR_FACTOR``).
    """
    overrides = list(spec.overrides)
    base = load_scenario(path, overrides=overrides)
    if spec.layouts:
        if "forest" not in base.raw:
            raise ConfigError(f"--layouts: {spec.name} has no [forest] table to draw layouts of")
        overrides.append(f"forest.layout_seed={cell.layout_seed}")
    uavs = cell.uavs if spec.uavs else None
    if spec.keep_density and uavs is not None:
        group = base.raw["groups"][0]
        own = int(group.get("count", 0))
        if own > 0 and uavs != own:
            spread = float(group.get("spread_m", 5.0)) * math.sqrt(uavs / own)
            overrides.append(f"groups.0.spread_m={spread:.3f}")
            if "forest" in base.raw:
                overrides.append(f"forest.clear_m={spread * DENSITY_CLEAR_FACTOR:.3f}")
    return load_scenario(
        path,
        seed=cell.seed,
        uavs=uavs,
        duration_s=spec.duration_s,
        fidelity=cell.fidelity,
        overrides=overrides,
    )


def check(spec: SweepSpec) -> list[Cell]:
    """The grid, after loading its first cell's scenario: bad input fails before any run."""
    with tempfile.TemporaryDirectory(prefix="swarm-sweep-") as tmp:
        path = Path(tmp) / f"{spec.name}.toml"
        path.write_text(spec.text, encoding="utf-8")
        grid = cells(spec, own_cell(load_scenario(path, overrides=spec.overrides)))
        cell_scenario(spec, grid[0], path)
        if spec.uavs:  # the largest size too: a spawn that cannot be drawn fails here
            cell_scenario(spec, max(grid, key=lambda c: c.uavs), path)
    return grid


def run_cell(spec: SweepSpec, cell: Cell) -> dict[str, str]:
    """Fly one cell and return its ``results.csv`` row (every value as text).

    A cell whose scenario is refused or whose run raises still gives a row, with ``error``
    set and ``success`` false, so one bad cell does not stop a sweep of thousands.
    """
    from swarmnet.sim import simulate

    start = time.perf_counter()
    row: dict[str, Any] = dict.fromkeys(COLUMNS)
    row["success"] = False
    try:
        with tempfile.TemporaryDirectory(prefix="swarm-cell-") as tmp:
            path = Path(tmp) / f"{spec.name}.toml"
            path.write_text(spec.text, encoding="utf-8")
            scenario = cell_scenario(spec, cell, path)
        metrics = simulate(scenario).metrics
    except Exception as exc:  # noqa: BLE001 - reported in the row, the sweep goes on
        row["error"] = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:300]
    else:
        row.update(row_from_metrics(scenario, metrics))
    row["wall_s"] = round(time.perf_counter() - start, 3)
    out = {k: _cell_text(row[k]) for k in COLUMNS}
    out["uavs"], out["layout_seed"], out["seed"], out["fidelity"] = cell.key()
    return out


def row_from_metrics(scenario: Scenario, metrics: dict[str, Any]) -> dict[str, Any]:
    """The ``results.csv`` values of one run's ``metrics.json``.

    Success: no collision, no penetration, and (with a goal) every UAV at the goal at once.
    """
    goal = metrics.get("goal") or {}
    progress = metrics.get("progress") or {}
    safe = metrics["collisions"] == 0 and metrics["obstacle_penetrations"] == 0
    arrived = goal.get("all_reached_at_s")
    return {
        "success": safe and (scenario.goal is None or arrived is not None),
        "collisions": metrics["collisions"],
        "obstacle_penetrations": metrics["obstacle_penetrations"],
        "goal_reached": goal.get("reached"),
        "all_reached_at_s": arrived,
        "longest_stall_s": progress.get("longest_stall_s"),
        "min_pair_distance_m": _rounded(metrics["min_pair_distance_m"], 4),
        "min_obstacle_distance_m": _rounded(metrics["min_obstacle_distance_m"], 4),
        "duration_s": metrics["duration_s"],
        "trajectory_sha256": metrics["trajectory_sha256"],
    }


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


def _cell_text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _parse(text: str) -> int | str | None:
    if text == "":
        return None
    try:
        return int(text)
    except ValueError:
        return text


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)
