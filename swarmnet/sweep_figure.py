"""The figure of a sweep: success rate and time to goal against swarm size (needs matplotlib)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path


def plot_sweep(rows: Iterable[dict[str, str]], path: Path, title: str) -> Path:
    """Draw ``path`` (PNG): per fidelity, success rate (%) and all-at-goal time by size.

    The time panel shows the median over the successful runs of each size and their range.
    Raises ImportError without matplotlib (the ``plot`` extra).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = [r for r in rows if r["uavs"]]
    fig, (ax_rate, ax_time) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for fidelity in sorted({r["fidelity"] for r in data}):
        mine = [r for r in data if r["fidelity"] == fidelity]
        sizes = sorted({int(r["uavs"]) for r in mine})
        rates, medians, lows, highs, timed = [], [], [], [], []
        for n in sizes:
            cell = [r for r in mine if int(r["uavs"]) == n]
            ok = [r for r in cell if r["success"] == "true"]
            rates.append(100.0 * len(ok) / len(cell))
            times = sorted(float(r["all_reached_at_s"]) for r in ok if r["all_reached_at_s"])
            if times:
                timed.append(n)
                mid = times[len(times) // 2]
                medians.append(mid)
                lows.append(mid - times[0])
                highs.append(times[-1] - mid)
        ax_rate.plot(sizes, rates, "o-", label=fidelity)
        if timed:
            ax_time.errorbar(
                timed, medians, yerr=[lows, highs], fmt="o-", capsize=3, label=fidelity
            )
    ax_rate.set(xlabel="UAVs", ylabel="success rate (%)", ylim=(0, 105), title="success")
    ax_time.set(xlabel="UAVs", ylabel="all at the goal (s)", title="time to goal (median, range)")
    for ax in (ax_rate, ax_time):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
