"""Parameter sweeps: one scenario flown for every combination of sizes, layouts and seeds.

A sweep is a ``SweepSpec`` (the scenario, its overrides, and the axes) expanded into
``Cell``s; ``run_cell`` flies one cell in whatever process it is sent to (a local worker or a
Dask worker: it takes the scenario's text, not a path, so a remote worker needs no copy of
the file) and returns its row of ``results.csv``. Keeping the rows across resumes and
summing them up is ``swarmnet.sweep_results``'s job; running the cells (processes, a
cluster, progress, interrupts) is the CLI's (``cli/sweep_cmd.py``).
"""

from __future__ import annotations

import math
import tempfile
import time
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


def _cell_text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _rounded(value: float | None, digits: int) -> float | None:
    return None if value is None else round(value, digits)
