"""The constants ``swarm compose`` shares with its parser, kept apart from ``cli.compose``.

``cli.tool_cmds`` builds the ``compose`` parser for every ``swarm`` call (``--help`` included)
and imports ``cli.compose`` only when the command runs: this module imports nothing, so the
parser's defaults come from the one definition without loading the compose writer.
"""

from __future__ import annotations

from typing import Final

ROUTER_PORT: Final = 7447
"""The port a router listens on inside the compose network (and on the host when published)."""
