"""What every ``swarm`` sub-command's ``--help`` ends with: its defaults and an example.

``finish_help(parser)`` gives each sub-command parser ``HelpFormatter`` (an option's default is
shown where its own help does not already say it) and appends its examples (``EXAMPLES``) to
its epilog, so the help of every command reads the same way: what it does (the description),
its options with their defaults, its exit codes where it has its own, and how to call it.
"""

from __future__ import annotations

import argparse
import textwrap

EXAMPLES: dict[str, tuple[str, ...]] = {
    "sim": (
        "swarm sim forest9_3d --out out/f9 --plot",
        "swarm sim nav_3d_5 --uavs 100 --duration 30 --set radio.range_m=20 --quiet",
    ),
    "check": ("swarm check worlds/*.toml",),
    "plot": ("swarm plot out/f9 --loops 0 300 1199",),
    "run": (
        "swarm run nav_3d_5 --out out/run",
        "swarm run nav_3d_5 --clock lockstep --routers 3 --radio-shards 2 --headless",
    ),
    "router": ("swarm router --listen tcp/127.0.0.1:7447 --insecure",),
    "radio": (
        "swarm radio nav_3d_5 --connect tcp/127.0.0.1:7447 --run r1",
        "swarm radio ctl --connect tcp/127.0.0.1:7447 --run r1 partition 0,1 2,3,4",
    ),
    "uav": ("swarm uav nav_3d_5 --id 3 --connect tcp/127.0.0.1:7447 --run r1",),
    "record": ("swarm record nav_3d_5 --out out/rec --connect tcp/127.0.0.1:7447 --run r1",),
    "clock": ("swarm clock nav_3d_5 --connect tcp/127.0.0.1:7447 --run r1 --await-service radio",),
    "fault": ("swarm fault kill uav3 --connect tcp/127.0.0.1:7447 --run r1",),
    "dash": ("swarm dash --connect tcp/127.0.0.1:7447 --run r1 --scenario nav_3d_5",),
    "replay": ("swarm replay out/f9 --speed 4",),
    "compose": (
        "swarm compose forest9_3d --out deploy/f9",
        "swarm compose nav_3d_5 --hosts 2 --host-names a.lan,b.lan --out deploy/two",
    ),
    "sweep": ("swarm sweep forest9_3d --uavs 9,15,30 --layouts 1-40 --keep-density --out out/sw",),
}
"""Per sub-command, command lines to show under "Examples" (each a real, valid call)."""

RADIO_CTL_EXAMPLES = (
    "swarm radio ctl --connect tcp/127.0.0.1:7447 --run r1 blackout 2",
    "swarm radio ctl --connect tcp/127.0.0.1:7447 --run r1 set loss.iid_p=0.3",
    "swarm radio ctl --connect tcp/127.0.0.1:7447 --run r1 heal",
)
"""``swarm radio ctl``'s examples (its parser is reached through ``swarm radio``)."""


class HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, with an option's default added where its help does not say it
    (``None``, ``False`` and empty lists say nothing), and indented lines of a description
    or epilog (the examples) kept as they are while the prose around them is wrapped."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        if (
            action.option_strings
            and "default" not in text.lower()
            and "%(default)" not in text
            and default is not None
            and default is not False
            and default is not argparse.SUPPRESS
            and default != []
        ):
            shown = default.__name__ if callable(default) else "%(default)s"
            text = f"{text} (default: {shown})" if text else f"default: {shown}"
        return text

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = []
        for paragraph in text.split("\n\n"):
            lines = paragraph.splitlines()
            if lines and all(line.startswith("  ") for line in lines[1:]) and len(lines) > 1:
                paragraphs.append("\n".join(indent + line for line in lines))  # a heading + lines
            else:
                flat = " ".join(paragraph.split())
                paragraphs.append(
                    textwrap.fill(flat, width, initial_indent=indent, subsequent_indent=indent)
                )
        return "\n\n".join(paragraphs)


def examples_text(lines: tuple[str, ...]) -> str:
    """An "Examples:" paragraph of command lines."""
    head = "Example:" if len(lines) == 1 else "Examples:"
    return head + "\n" + "\n".join(f"  {line}" for line in lines)


def with_examples(parser: argparse.ArgumentParser, lines: tuple[str, ...]) -> None:
    """Give ``parser`` the house formatter and ``lines`` after its epilog."""
    parser.formatter_class = HelpFormatter
    if lines:
        parser.epilog = "\n\n".join(p for p in (parser.epilog, examples_text(lines)) if p)


def finish_help(parser: argparse.ArgumentParser) -> None:
    """Every sub-command of ``parser`` (the ``swarm`` parser) with the house formatter and its
    examples; ``parser`` itself with the formatter."""
    parser.formatter_class = HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                with_examples(sub, EXAMPLES.get(name, ()))
