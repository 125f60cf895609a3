"""The figures behind the README's Section-4 table: every world over seeds, one line each.

.venv/bin/python benchmarks/section4_summary.py [--fidelity kinematic] [--seeds 1 2 3 4 5]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from swarmnet.config import load_scenario
from swarmnet.sim import simulate

WORLDS = Path(__file__).resolve().parents[1] / "worlds"


def pentagon_gaps(positions: np.ndarray, goal: tuple[float, float, float]) -> np.ndarray:
    final = positions[-1]
    angles = np.sort(np.degrees(np.arctan2(final[:, 1] - goal[1], final[:, 0] - goal[0])))
    return np.diff(np.concatenate([angles, [angles[0] + 360.0]]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fidelity", default="kinematic", choices=("kinematic", "multirotor"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    args = parser.parse_args()
    print(
        "| world | seed | edge mean / std (m) | min pair (m) | min obstacle (m) | goal "
        "| spread (m) | split | notes |"
    )
    print("|---|---:|---|---:|---:|---|---:|---|---|")
    for path in sorted(WORLDS.glob("*.toml")):
        for seed in args.seeds:
            r = simulate(load_scenario(path, seed=seed, fidelity=args.fidelity))
            m = r.metrics
            lat = m["lattice"]
            edge = (
                f"{lat['edge_mean_m']:.3f} / {lat['edge_std_m']:.3f}" if lat["edge_mean_m"] else "–"
            )
            goal = m["goal"]
            obst = m["min_obstacle_distance_m"]
            notes = ""
            if goal and r.scenario.mode == "planar" and path.stem.startswith("nav"):
                gaps = pentagon_gaps(r.positions, r.scenario.goal.position)
                notes = f"angles {gaps.min():.0f}–{gaps.max():.0f}°"
            reached = f"{goal['reached']}/{m['uavs']}" if goal else "–"
            spread = f"{goal['distance_spread_m']:.2f}" if goal else "–"
            clearance = "–" if obst is None else f"{obst:.2f}"
            print(
                f"| {path.stem} | {seed} | {edge} | {m['min_pair_distance_m']:.2f} | "
                f"{clearance} | {reached} | {spread} | {m['side_split']} | {notes} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
