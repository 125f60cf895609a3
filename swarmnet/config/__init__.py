"""Scenario files (TOML) to ``Scenario`` objects, with errors that name the key and the value.

Format (docs/scenarios.md has the full reference)::

    name = "cylinder_planar_5"      # defaults to the file name
    mode = "planar"                 # "planar" (constant altitude) or "3d"
    seed = 1
    duration_s = 80.0
    [altitude]  min_m = 5.0  max_m = 5.0
    [[groups]]  count = 5  center = [0, 0, 5]  spread_m = 5.0
    [goal]      position = [50, 0, 5]  tolerance_m = 5.0
    [[obstacles]] type = "cylinder"  x = 25.0  y = 0.0  radius_m = 1.0
    [forest]    area = [x0, y0, x1, y1]  count = 40  ...   # a seeded, generated forest
    [swarm] [odometry] [radio] [flight]   # parameter overrides (the dataclasses' fields)

The package: ``load`` (read a file, apply ``--set``, build the ``Scenario``), ``params``
(parameter dataclasses from tables), ``world`` (altitude, obstacles, forest, goal, spawns) and
``fields`` (one checked value each).

Every problem is raised as ``ConfigError("key.path: what is wrong, got VALUE")``; the CLI
prints it and exits with code 2.
"""

from swarmnet.config.fields import MAX_COORDINATE_M
from swarmnet.config.load import apply_override, build_scenario, load_scenario, read_toml
from swarmnet.config.params import build_params
from swarmnet.config.world import MAX_PROCESS_UAVS, MAX_UAVS

__all__ = [
    "MAX_COORDINATE_M",
    "MAX_PROCESS_UAVS",
    "MAX_UAVS",
    "apply_override",
    "build_params",
    "build_scenario",
    "load_scenario",
    "read_toml",
]
