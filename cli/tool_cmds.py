"""``swarm`` sub-commands of tools around a run: dash, compose."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

Handler = Callable[[argparse.Namespace], int]


def register(
    sub: Any, scenario_options: Callable[[argparse.ArgumentParser], None]
) -> dict[str, Handler]:
    """Add this module's sub-parsers to ``sub``; return their handlers by command name."""
    return {}
