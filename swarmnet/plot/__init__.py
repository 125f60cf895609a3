"""Figures of a recorded run, the kinds Section 4 of the thesis shows (``swarm plot DIR``).

``plot_run`` reads ``DIR/run.mcap`` (and ``DIR/metrics.json`` for a summary line) and writes:

``trajectories_top.png``  top view, one panel per chosen loop t: trajectories so far, obstacles,
                          goal, UAV positions with velocity arrows (thesis Figs. 28–52)
``trajectories_3d.png``   the same in 3D, whole run (3d mode only)
``pair_distances.png``    every pairwise distance over t, with d and the lattice band (Figs. 32/34)
``goal_distance.png``     each UAV's distance to the goal over t (Figs. 37/39; only with a goal)
``obstacle_distance.png`` each UAV's distance to the closest obstacle surface (Figs. 53/55)

The package: ``run`` (``plot_run``: inputs and which figures), ``figures`` (one function a
figure), ``geometry`` (the distances they plot).

matplotlib is an optional extra: it is imported only inside the functions that draw, and
figures are drawn on ``Figure`` objects with the Agg canvas, never through pyplot, so no global
backend state.
"""

from swarmnet.plot.figures import LATTICE_EDGE_M, LATTICE_TOLERANCE_M
from swarmnet.plot.geometry import closest_obstacle_distance, obstacle_distance, pair_distances
from swarmnet.plot.run import DEFAULT_PANELS, plot_run

__all__ = [
    "DEFAULT_PANELS",
    "LATTICE_EDGE_M",
    "LATTICE_TOLERANCE_M",
    "closest_obstacle_distance",
    "obstacle_distance",
    "pair_distances",
    "plot_run",
]
