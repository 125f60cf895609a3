"""The radio graph of a recorded run as a PNG: who heard whom, top view, at a few moments.

``plot_radio_graph(run, path)`` draws, for each chosen loop, the UAVs (their ids), the trees
and the goal direction, and the links of that loop as ``/swarm/radio`` has them
(``swarmnet.radio_graph.classify``): green heard both ways that loop, orange one way, grey
dotted a neighbour held from an earlier loop but not heard in this one, red dashed the links
lost since the loop before. ``swarm plot DIR`` writes it as ``radio_graph.png``; it needs the
``plot`` extra (matplotlib), like the other figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from swarmnet.core.types import Cylinder
from swarmnet.radio_graph import classify, links
from swarmnet.record import RunData
from swarmnet.scenario import obstacles_from_meta

VIEW_HALF_M = 9.0
"""Each panel shows this far round the swarm's centre."""
MOVING_MPS = 0.5
"""A loop counts as "on the way" while the UAVs' mean speed is above this."""
_GREEN, _ORANGE, _RED, _GREY = "#2a9d3f", "#f08c00", "#d62828", "#8d99ae"


def default_loops(run: RunData, panels: int = 3) -> list[int]:
    """Loops to show while the swarm is on its way (mean speed above ``MOVING_MPS``): evenly
    spaced over that time, the nearest one replaced by the loop that lost the most links."""
    n = len(run.loops)
    with np.errstate(invalid="ignore"):
        speed = np.nanmean(np.linalg.norm(run.velocities, axis=2), axis=1)
    moving = [k for k in range(n) if speed[k] > MOVING_MPS] or list(range(n))
    first, last = moving[0], moving[-1]
    spread = [round(first + f * (last - first)) for f in np.linspace(0.15, 0.85, panels)]
    lost = {k: _lost(run, k) for k in moving}
    worst = max(lost, key=lambda k: (lost[k], -k))
    if lost[worst]:
        spread[min(range(panels), key=lambda i: abs(spread[i] - worst))] = worst
    return sorted(set(spread))


def _positions(run: RunData, k: int) -> dict[int, tuple[float, float, float]]:
    out = {}
    for col, uid in enumerate(run.uav_ids):
        p = run.positions[k, col]
        if np.all(np.isfinite(p)):
            out[uid] = (float(p[0]), float(p[1]), float(p[2]))
    return out


def _pairs(run: RunData, k: int) -> set[tuple[int, int]]:
    mutual, one_way = links(run.neighbours[k], _positions(run, k))
    return set(mutual) | set(one_way)


def _lost(run: RunData, k: int) -> int:
    return len(_pairs(run, k - 1) - _pairs(run, k)) if k > 0 else 0


def plot_radio_graph(run: RunData, path: Path, at_loops: Sequence[int] | None = None) -> Path:
    """Write the figure to ``path`` (PNG) and return it."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt
    from matplotlib.lines import Line2D

    loops = list(at_loops) if at_loops is not None else default_loops(run)
    obstacles = obstacles_from_meta(run.meta)
    fig, axes = plt.subplots(1, len(loops), figsize=(4.2 * len(loops), 4.6), squeeze=False)
    for ax, k in zip(axes[0], loops, strict=True):
        pos = _positions(run, k)
        heard = None if run.heard is None else run.heard[k]
        mutual, one_way, held = classify(run.neighbours[k], heard, pos)
        lost = sorted(_pairs(run, k - 1) - _pairs(run, k)) if k > 0 else []
        lost = [p for p in lost if p[0] in pos and p[1] in pos]
        for pairs, color, style, width in (
            (held, _GREY, ":", 1.2),
            (mutual, _GREEN, "-", 1.4),
            (one_way, _ORANGE, "-", 1.8),
            (lost, _RED, "--", 2.0),
        ):
            for a, b in pairs:
                ax.plot(
                    [pos[a][0], pos[b][0]], [pos[a][1], pos[b][1]], style, color=color, lw=width
                )
        xy = np.array([p[:2] for p in pos.values()]) if pos else np.zeros((1, 2))
        cx, cy = xy.mean(axis=0)
        for ob in obstacles:
            if isinstance(ob, Cylinder):
                ax.add_patch(plt.Circle((ob.x, ob.y), ob.radius, color="0.45", alpha=0.8))
        for uid, p in pos.items():
            ax.plot(p[0], p[1], "o", color="#1d3557", ms=9, zorder=3)
            ax.text(p[0], p[1], str(uid), color="white", ha="center", va="center", fontsize=7,
                    zorder=4)  # fmt: skip
        ax.set_xlim(cx - VIEW_HALF_M, cx + VIEW_HALF_M)
        ax.set_ylim(cy - VIEW_HALF_M, cy + VIEW_HALF_M)
        ax.set_aspect("equal")
        ax.set_title(
            f"t = {run.t[k]:.1f} s: heard {len(mutual)} both ways, {len(one_way)} one way; "
            f"{len(held)} not heard, {len(lost)} lost",
            fontsize=8.5,
        )
        ax.set_xlabel("x (m)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("y (m)")
    name = run.meta.get("name", "run")
    fig.suptitle(f"{name}: who hears whom through the radio (top view)", fontsize=11)
    fig.legend(
        handles=[
            Line2D([], [], color=_GREEN, lw=1.4, label="heard both ways this loop"),
            Line2D([], [], color=_ORANGE, lw=1.8, label="heard one way"),
            Line2D([], [], color=_GREY, lw=1.2, ls=":", label="neighbour not heard this loop"),
            Line2D([], [], color=_RED, lw=2.0, ls="--", label="lost since the loop before"),
            Line2D([], [], marker="o", color="0.45", ls="", ms=8, label="tree"),
        ],
        loc="lower center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=5,
        fontsize=8,
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
