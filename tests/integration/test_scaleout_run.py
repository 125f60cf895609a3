"""``swarm run --routers R --radio-shards K`` for real (``docs/scale-out.md``).

A mesh of 3 routers and a radio of 2 shards, secured as every run is (usrpwd and access control
on each router), fly the lockstep run ``swarm sim`` flies, to the bit; bad layouts are refused
before anything starts; and a realtime mesh survives the death of one shard and of one router.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
from conftest import ROOT, SwarmProcess, read_json

from cli.main import main

pytestmark = pytest.mark.multiprocess

SwarmCli = Callable[..., SwarmProcess]


def _sim(out: Path, *args: str) -> dict:  # type: ignore[type-arg]
    proc = subprocess.run(
        [sys.executable, "-m", "cli", "sim", "nav_3d_5", *args, "--quiet", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=120, start_new_session=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return read_json(out / "metrics.json")


def test_lockstep_on_3_routers_and_2_radio_shards_is_bit_identical_to_sim(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    """The acceptance line of issue 13: the same ``trajectory_sha256`` as ``swarm sim``."""
    out = tmp_path / "run"
    launcher = swarm_cli(
        "run", "nav_3d_5", "--clock", "lockstep", "--routers", "3", "--radio-shards", "2",
        "--headless", "--out", str(out), name="launcher",
    )  # fmt: skip
    code = launcher.wait(timeout=200)
    sim = _sim(tmp_path / "sim")
    assert code == 0, launcher.stderr()
    run = read_json(out / "metrics.json")
    assert run["trajectory_sha256"] == sim["trajectory_sha256"]
    assert run["radio"] == sim["radio"]  # the two shards' counters add up to one radio's
    assert run["security"]["access_control"] is True
    runtime = read_json(out / "runtime.json")
    assert runtime["missing_samples"] == 0 and runtime["lost"] == []
    names = set(runtime["processes"])
    assert {"router0", "router1", "router2", "radio0", "radio1", "record"} <= names
    assert len(set(runtime["endpoints"])) == 3
    # Every child ended by itself, with 0.
    assert {n: p["exit"] for n, p in runtime["processes"].items() if p["exit"] != 0} == {}


@pytest.mark.parametrize(
    ("option", "value"),
    [("--routers", "0"), ("--radio-shards", "0"), ("--radio-shards", "6"), ("--routers", "9")],
)
def test_an_impossible_layout_is_exit_2_naming_the_option(
    option: str, value: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["run", "nav_3d_5", "--headless", option, value])
    assert code == 2
    err = capsys.readouterr().err
    assert f"{option}:" in err and value in err and "Traceback" not in err


@pytest.mark.slow
def test_a_realtime_mesh_restarts_a_dead_shard_and_a_dead_router(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    out = tmp_path / "run"
    faults = (
        'faults=[{t_s=3.0, action="kill", target="radio1"}, '
        '{t_s=7.0, action="kill", target="router1"}]'
    )
    launcher = swarm_cli(
        "run", "nav_3d_5", "--routers", "2", "--radio-shards", "2", "--headless",
        "--duration", "16", "--set", faults, "--out", str(out), name="launcher",
    )  # fmt: skip
    code = launcher.wait(timeout=150)
    assert code == 0, launcher.stderr()
    metrics = read_json(out / "metrics.json")
    outcomes = [(f["target"], f["outcome"]) for f in metrics["faults"]]
    assert outcomes == [("radio1", "recovered"), ("router1", "recovered")]
    assert metrics["aborted"] is None and metrics["collisions"] == 0
    runtime = read_json(out / "runtime.json")
    assert runtime["restarts"] == {"radio1": 1, "router1": 1}
    assert runtime["lost"] == []
    # Both shards' counters, the replaced shard's included: ~16 s x 10 Hz x 5 x 4 links.
    assert metrics["radio"]["sent"] > 0.7 * 16 * 10 * 5 * 4
