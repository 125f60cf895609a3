"""Every ``swarm`` sub-command's ``--help`` and its answer to bad input.

The help says what the command does, shows every option's default and ends with examples that
the parser accepts; a bad value on the command line is one line naming the option and the
value, exit code 2, no traceback (``cli.help_text``, ``cli.common.endpoint``,
``cli.common.output_dir``).
"""

from __future__ import annotations

import argparse
import shlex
from pathlib import Path

import pytest
from conftest import run_swarm

from cli import main as cli_main
from cli.help_text import EXAMPLES, RADIO_CTL_EXAMPLES
from cli.radio_ctl import ctl_parser
from swarmnet.exit_codes import EXIT_BAD_INPUT


def sub_parsers() -> dict[str, argparse.ArgumentParser]:
    """Every sub-command's parser by name, ``radio ctl`` included."""
    parser = cli_main.build_parser()
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    found = dict(action.choices)
    found["radio ctl"] = ctl_parser(cli_main._Parser)
    return found


PARSERS = sub_parsers()


def test_every_command_has_examples() -> None:
    assert set(EXAMPLES) | {"radio ctl"} == set(PARSERS)


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_help_says_what_the_command_does_and_how_to_call_it(name: str) -> None:
    text = PARSERS[name].format_help()
    assert f"usage: swarm {name}" in text
    assert PARSERS[name].description, name  # what it does
    examples = text.split("Example", 1)[1].splitlines()[1:]
    calls = [line.strip() for line in examples if line.startswith("  swarm ")]
    assert calls and all(call.startswith(f"swarm {name} ") for call in calls), text


@pytest.mark.parametrize(
    "example", [*(e for lines in EXAMPLES.values() for e in lines), *RADIO_CTL_EXAMPLES]
)
def test_every_example_is_a_valid_call(example: str) -> None:
    """The parser accepts it (parsing runs nothing)."""
    args = cli_main.build_parser().parse_args(shlex.split(example)[1:])
    assert args.command == shlex.split(example)[1]


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_help_shows_every_default(name: str) -> None:
    parser = PARSERS[name]
    formatter = parser._get_formatter()
    for action in parser._actions:
        default = action.default
        if not action.option_strings or default in (None, False, [], argparse.SUPPRESS):
            continue
        shown = formatter._get_help_string(action) or ""
        assert "default" in shown.lower(), (name, action.option_strings, shown)


def answer(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    """Exit code and stderr of ``swarm ARGV`` run in this process."""
    try:
        code = cli_main.main(argv)
    except SystemExit as exc:  # argparse's errors
        code = int(exc.code or 0)
    return code, capsys.readouterr().err


BAD = "/proc/no-such-dir"
"""An --out that cannot be made (``/proc`` takes no new folders)."""


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["sim", "nav_3d_5", "--out", BAD, "--quiet"], "--out"),
        (["sweep", "nav_3d_5", "--uavs", "5", "--out", BAD, "--quiet"], "--out"),
        (["compose", "nav_3d_5", "--out", BAD], "--out"),
        (["compose", "nav_3d_5", "--hosts", "2", "--radio-shards", "0", "--out", BAD], "0"),
        (["router", "--listen", "tcp/127.0.0.1:99999", "--insecure"], "--listen"),
        (["router", "--connect", "tcp/127.0.0.1", "--insecure"], "--connect"),
        (["radio", "nav_3d_5", "--connect", "bogus", "--run", "r", "--insecure"], "--connect"),
        (["fault", "kill", "uav1", "--connect", "udp/h:1", "--run", "r"], "--connect"),
        (["dash", "--connect", "tcp/:7447", "--run", "r"], "--connect"),
        (["sim", "nav_3d_5", "--set", "radio.range_m=abc"], "radio.range_m"),
    ],
)
def test_bad_input_is_one_line_naming_the_key_exit_2(
    argv: list[str], named: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = answer(argv, capsys)
    assert code == EXIT_BAD_INPUT, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and named in lines[0] and "Traceback" not in err, err
    if "--out" in argv and named == "--out":
        assert BAD in lines[0]
    assert not Path(BAD).exists()


def test_a_uav_not_in_the_scenario_is_bad_input_before_connecting() -> None:
    """``--id`` is checked before the router is dialled (nothing listens on port 1)."""
    args = ("uav", "nav_3d_5", "--id", "99", "--connect", "tcp/127.0.0.1:1", "--run", "r")
    proc = run_swarm(*args, "--insecure", timeout=60)
    assert proc.returncode == EXIT_BAD_INPUT, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "error: --id: UAV 99 is not in the scenario (ids [0, 1, 2, 3, 4])"
    ]


@pytest.mark.parametrize(
    "argv",
    [
        ["sim", "nav_3d_5"],
        ["run", "nav_3d_5"],
        ["sweep", "nav_3d_5", "--out", "/proc/unused"],
        ["compose", "nav_3d_5"],
        ["radio", "nav_3d_5", "--connect", "tcp/127.0.0.1:1", "--run", "r"],
    ],
)
def test_an_unknown_option_points_at_the_sub_commands_help(
    argv: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    """argparse reports it from the top parser; the line names the option and the help of
    the sub-command that does not know it."""
    code, err = answer([*argv, "--no-such-option", "7"], capsys)
    assert code == EXIT_BAD_INPUT, err
    (line,) = err.strip().splitlines()
    assert "--no-such-option 7" in line and f"(see: swarm {argv[0]} --help)" in line, line
