"""What the radio channel tests share: positions on the x axis from the origin."""

from __future__ import annotations

ORIGIN = (0.0, 0.0, 0.0)


def at_x(x: float) -> tuple[float, float, float]:
    """The point ``x`` m along the x axis (distance ``x`` from ``ORIGIN``)."""
    return (x, 0.0, 0.0)
