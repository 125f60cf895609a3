"""Bad options of the single-process commands (radio, uav, record, clock, dash, fault, radio ctl)
are bad input before anything connects: exit 2, one line naming the option and the value.

Found by trying them (docs/benchmarks.md, "Judging the claims", session 12): with a router up,
``--run a/b`` got as far as building a key and left by a ValueError's traceback (exit 1);
``--decision-log`` / ``--probe-log`` into a missing folder by a FileNotFoundError's traceback
once the process had flown; ``--epoch nan`` made the radio exit 3, ``--watch-pid -5`` exit 4,
and ``--watch-pid 0`` wait for ever (``kill(0, 0)``: our own process group is always alive);
``swarm fault --timeout -1`` left by a traceback of ``queue.get``.
The endpoint below has nobody listening, so a case that is not refused at parsing would spend
the client's 30 s connection retry and exit 3, not 2.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from cli import main as cli_main
from swarmnet.exit_codes import EXIT_BAD_INPUT

LINK = ["--connect", "tcp/127.0.0.1:9", "--insecure"]

CASES = [
    (["radio", "nav_3d_5", *LINK, "--run", "a/b"], "--run", "'a/b'"),
    (["uav", "nav_3d_5", *LINK, "--run", "a b", "--id", "0"], "--run", "'a b'"),
    (["record", "nav_3d_5", *LINK, "--run", "a*", "--out", "OUT"], "--run", "'a*'"),
    (["clock", "nav_3d_5", *LINK, "--run", "x/y"], "--run", "'x/y'"),
    (["dash", *LINK, "--run", "a/b"], "--run", "'a/b'"),
    (["fault", "kill", "uav1", *LINK, "--run", "a/b"], "--run", "'a/b'"),
    (["fault", "kill", "uav1", *LINK, "--run", "r", "--timeout", "-1"], "--timeout", "-1"),
    (["fault", "kill", "uav1", *LINK, "--run", "r", "--timeout", "nan"], "--timeout", "nan"),
    (["radio", "ctl", *LINK, "--run", "a/b", "heal"], "--run", "'a/b'"),
    (["compose", "nav_3d_5", "--run", "a/b", "--out", "OUT"], "--run", "'a/b'"),
    (["radio", "nav_3d_5", *LINK, "--run", "r", "--watch-pid", "0"], "--watch-pid", "0"),
    (
        ["uav", "nav_3d_5", *LINK, "--run", "r", "--id", "0", "--watch-pid", "-5"],
        "--watch-pid",
        "-5",
    ),
    (["router", "--insecure", "--watch-pid", "x"], "--watch-pid", "'x'"),
    (["radio", "nav_3d_5", *LINK, "--run", "r", "--epoch", "nan"], "--epoch", "nan"),
    (["radio", "nav_3d_5", *LINK, "--run", "r", "--epoch", "inf"], "--epoch", "inf"),
    (
        ["radio", "nav_3d_5", *LINK, "--run", "r", "--decision-log", "/nonexistent/d.csv"],
        "--decision-log",
        "'/nonexistent/d.csv'",
    ),
    (
        ["uav", "nav_3d_5", *LINK, "--run", "r", "--id", "0", "--probe-log", "OUT"],
        "--probe-log",
        "is a folder",
    ),
]


def _exit_code(argv: list[str]) -> int | str | None:
    """``swarm ARGV``'s exit code: returned, or raised by argparse as ``SystemExit``."""
    try:
        return cli_main.main(argv)
    except SystemExit as e:
        return e.code


@pytest.mark.parametrize(("argv", "option", "value"), CASES, ids=lambda c: str(c)[:40])
def test_a_bad_process_option_is_bad_input_before_connecting(
    argv: list[str],
    option: str,
    value: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    argv = [str(tmp_path) if a == "OUT" else a for a in argv]
    assert _exit_code(argv) == EXIT_BAD_INPUT
    captured = capsys.readouterr()
    lines = [line for line in (captured.err + captured.out).splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert option in lines[0] and value in lines[0], lines[0]
    assert "Traceback" not in captured.err


def test_a_good_measurement_log_path_is_taken(tmp_path: Path) -> None:
    from cli.common import new_file

    assert new_file(str(tmp_path / "d.csv")) == tmp_path / "d.csv"
