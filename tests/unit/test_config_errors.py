"""Bad scenarios: each gives exit code 2 and one line naming the problem, never a traceback."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest
from conftest import run_swarm

GOOD = """
mode = "3d"
duration_s = 10.0
[altitude]
min_m = 2.0
max_m = 10.0
[[groups]]
count = 4
center = [0.0, 0.0, 5.0]
"""

CASES: dict[str, tuple[str, str]] = {
    # name: (file text, text the one-line message must contain)
    "not_toml": ("mode = = 3d\n[[groups", "not valid TOML"),
    "empty": ("   \n", "empty"),
    "unknown_top_key": ('colour = "red"\n' + GOOD, "error: colour: unknown key"),
    "unknown_nested_key": (
        GOOD + "[swarm.separation]\nreach_m = 3.0\n",
        "swarm.separation.reach_m",
    ),
    "wrong_type": (GOOD.replace("duration_s = 10.0", 'duration_s = "long"'), "duration_s"),
    "negative_distance": (
        GOOD + "[swarm.separation]\ndistance_m = -1.0\n",
        "swarm.separation.distance_m: must be a finite number > 0, got -1.0",
    ),
    "nan_distance": ("uav_radius_m = nan\n" + GOOD, "error: uav_radius_m: must be a finite number"),
    "zero_uavs": (GOOD.replace("count = 4", "count = 0"), "groups[0].count: must be at least 1"),
    "alt_min_above_max": (
        GOOD.replace("min_m = 2.0", "min_m = 12.0"),
        "altitude.min_m: must be <= altitude.max_m",
    ),
    "spawn_inside_obstacle": (
        GOOD.replace("count = 4", "positions = [[0.0, 0.0, 5.0], [5.0, 0.0, 5.0]]")
        + '[[obstacles]]\ntype = "cylinder"\nx = 5.0\ny = 0.0\nradius_m = 1.0\n',
        "UAV 1 spawns inside obstacle 0",
    ),
    "goal_inside_obstacle": (
        GOOD
        + "[goal]\nposition = [30.0, 0.0, 5.0]\n"
        + '[[obstacles]]\ntype = "box"\ncenter = [30.0, 0.0, 5.0]\nsize = [2.0, 2.0, 10.0]\n',
        "goal.position: lies inside obstacle 0",
    ),
    "absurd_uav_count": (GOOD.replace("count = 4", "count = 1000000"), "groups[0].count: at most"),
    "planar_two_altitudes": (GOOD.replace('mode = "3d"', 'mode = "planar"'), "planar mode"),
    "bad_obstacle_type": (GOOD + '[[obstacles]]\ntype = "cone"\n', "obstacles[0].type"),
    "bad_radio_loss": (GOOD + "[radio.loss]\niid_p = 1.5\n", "radio.loss.iid_p"),
}


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return run_swarm(*args, timeout=60)


def assert_one_clear_error(proc: subprocess.CompletedProcess[str], expected: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert expected in lines[0], lines[0]


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_scenario_is_one_clear_error(case: str, tmp_path: Path) -> None:
    text, expected = CASES[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    assert_one_clear_error(run_cli("check", str(path)), expected)


def test_missing_file(tmp_path: Path) -> None:
    assert_one_clear_error(run_cli("sim", str(tmp_path / "nope.toml")), "no such file")


def test_directory_instead_of_file(tmp_path: Path) -> None:
    assert_one_clear_error(run_cli("check", str(tmp_path)), "is a directory")


def test_bad_override_names_the_key(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    proc = run_cli("sim", str(path), "--set", "swarm.cohesion.gain=-2", "--quiet")
    assert_one_clear_error(proc, "swarm.cohesion.gain: must be a finite number >= 0, got -2.0")


def test_good_file_checks_ok(tmp_path: Path) -> None:
    path = tmp_path / "good.toml"
    path.write_text(GOOD)
    proc = run_cli("check", str(path))
    assert proc.returncode == 0, proc.stderr
    assert "4 UAVs" in proc.stdout
