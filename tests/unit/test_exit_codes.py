"""Exit codes by kind of failure, defined once (``swarmnet.exit_codes``)."""

from __future__ import annotations

import argparse
import ast
import json
from pathlib import Path

import pytest

from cli import main as cli_main
from swarmnet import exit_codes
from swarmnet.errors import (
    CodecError,
    ConfigError,
    NumericalError,
    SafetyError,
    SwarmError,
    TransportError,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("error", "code"),
    [
        (ConfigError("swarm.x: must be > 0, got -1"), exit_codes.EXIT_BAD_INPUT),
        (SafetyError("2 collision(s)"), exit_codes.EXIT_SAFETY),
        (TransportError("router down"), exit_codes.EXIT_INFRASTRUCTURE),
        (CodecError("bad payload"), exit_codes.EXIT_INFRASTRUCTURE),
        (NumericalError("NaN state"), exit_codes.EXIT_INFRASTRUCTURE),
        (SwarmError("other"), exit_codes.EXIT_INFRASTRUCTURE),
        (KeyboardInterrupt(), exit_codes.EXIT_INTERRUPTED),
    ],
)
def test_cli_maps_each_error_kind_to_its_code(
    monkeypatch: pytest.MonkeyPatch, error: BaseException, code: int
) -> None:
    def failing(_args: argparse.Namespace) -> int:
        raise error

    cli_main.build_parser()  # fills COMMANDS with the runtime's and tools' handlers
    monkeypatch.setitem(cli_main.COMMANDS, "check", failing)
    assert cli_main.main(["check", "anything.toml"]) == code


def test_a_transport_failure_is_not_reported_as_a_collision() -> None:
    assert exit_codes.EXIT_INFRASTRUCTURE != exit_codes.EXIT_SAFETY


def _exit_constants_defined_in(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: list[str] = []
    for node in tree.body:
        targets: list[ast.expr] = []
        if isinstance(node, ast.Assign):
            targets = list(node.targets)
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        for target in targets:
            elements = target.elts if isinstance(target, ast.Tuple) else [target]
            names += [e.id for e in elements if isinstance(e, ast.Name)]
    return [n for n in names if n.startswith("EXIT_")]


def test_exit_codes_are_defined_in_one_module_only() -> None:
    home = ROOT / "swarmnet" / "exit_codes.py"
    elsewhere = {
        str(p.relative_to(ROOT)): names
        for package in ("swarmnet", "cli")
        for p in sorted((ROOT / package).rglob("*.py"))
        if p != home and (names := _exit_constants_defined_in(p))
    }
    assert elsewhere == {}
    assert len(set(_exit_constants_defined_in(home))) == 6


def test_a_collision_raises_safety_error_after_the_metrics_are_written(tmp_path: Path) -> None:
    from swarmnet.evaluation import check_safety

    out = tmp_path / "run"
    args = ["sim", "nav_planar_5", "--duration", "2", "--set", "uav_radius_m=3", "--quiet"]
    assert cli_main.main([*args, "--out", str(out)]) == exit_codes.EXIT_SAFETY
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["collisions"] > 0
    with pytest.raises(SafetyError, match="collision"):
        check_safety(metrics)
    check_safety({**metrics, "collisions": 0, "obstacle_penetrations": 0})  # no error


def test_uav_limits_are_bad_input_with_the_limit_named(capsys: pytest.CaptureFixture[str]) -> None:
    from swarmnet.config import MAX_PROCESS_UAVS, MAX_UAVS

    sim = ["sim", "nav_3d_5", "--uavs", str(MAX_UAVS + 1), "--quiet"]
    assert cli_main.main(sim) == exit_codes.EXIT_BAD_INPUT
    assert f"at most {MAX_UAVS} UAVs" in capsys.readouterr().err
    spread = ["--set", "groups.0.spread_m=100"]
    run = ["run", "nav_3d_5", "--uavs", str(MAX_PROCESS_UAVS + 1), *spread, "--headless"]
    assert cli_main.main(run) == exit_codes.EXIT_BAD_INPUT
    assert f"one process per UAV, at most {MAX_PROCESS_UAVS}" in capsys.readouterr().err
