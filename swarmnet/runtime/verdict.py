"""What a multi-process run's verdict says: coverage, infrastructure failures, the exit code.

A fault-injection tool whose verdict says "success" when its router died cannot be trusted for
anything else, so the verdict is computed from what was *received*, not from what was meant:

``coverage``
    the fraction of loops x UAVs for which a truth sample arrived.
data gaps
    samples missing that the run should have had: every missing sample of a UAV that was not
    lost, and a lost UAV's missing samples *before* its last one. A lost UAV's samples after
    its loss are not a data loss: the swarm lost a UAV, ``runtime.json`` ``lost`` says so.
    Nor are the loops a UAV did not fly because a fault froze it (``stop``): those cells come
    in ``excused``.
``aborted``
    ``None``, or why the run could not fly to its end (its router died and did not come back).

The exit code (``swarmnet.exit_codes``): 130 interrupted, 1 a collision or penetration, 3 an
infrastructure failure (aborted, data gaps, a service that died and stayed dead, a recording
that lost more than it may), else 0.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from swarmnet.exit_codes import EXIT_INFRASTRUCTURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_SAFETY


def fault_windows(
    shape: tuple[int, int],
    dt: float,
    frozen: Iterable[tuple[int, float, float]],
    slack_s: float = 1.0,
) -> np.ndarray:
    """The (loops, UAVs) cells a fault excused: ``(column, t_s, duration_s)`` of each UAV it
    froze, from ``t_s`` to ``slack_s`` past the end (a thawed UAV skips to the present)."""
    mask = np.zeros(shape, dtype=bool)
    for col, t_s, duration_s in frozen:
        start = max(0, int(t_s / dt))
        end = min(shape[0], int(np.ceil((t_s + duration_s + slack_s) / dt)))
        mask[start:end, col] = True
    return mask


def coverage(seen: np.ndarray) -> float:
    """Fraction of (loop, UAV) cells of ``seen`` (loops x UAVs, bool) holding a sample."""
    return float(seen.mean()) if seen.size else 1.0


def data_gaps(
    seen: np.ndarray, lost_columns: Iterable[int], excused: np.ndarray | None = None
) -> int:
    """Samples missing that should have arrived (see the module docstring)."""
    missing = ~seen if excused is None else ~(seen | excused)
    lost = set(lost_columns)
    gaps = 0
    for col in range(seen.shape[1]):
        column = missing[:, col]
        if col in lost:
            got = np.flatnonzero(~column)
            # Before its last sample a lost UAV was alive: a hole there is a loss of data.
            gaps += int(column[: got[-1]].sum()) if got.size else 0
        else:
            gaps += int(column.sum())
    return gaps


def infrastructure_failures(
    *, aborted: str | None, gaps: int, dead_services: Sequence[str]
) -> list[str]:
    """Why the run is an infrastructure failure, one line each; empty if it is not."""
    out = []
    if aborted is not None:
        out.append(f"aborted: {aborted}")
    if gaps:
        out.append(f"{gaps} truth sample(s) missing from UAVs that were flying")
    out += [f"{name} died and stayed dead" for name in dead_services]
    return out


def exit_code(*, interrupted: bool, metrics: dict[str, Any] | None, failures: Sequence[str]) -> int:
    """The run's exit code: interrupted, else a collision or penetration (safety), else any failure
    or no metrics (infrastructure), else 0."""
    if interrupted:
        return EXIT_INTERRUPTED
    if metrics is not None and (metrics["collisions"] or metrics["obstacle_penetrations"]):
        return EXIT_SAFETY
    if failures or metrics is None:
        return EXIT_INFRASTRUCTURE
    return EXIT_OK
