"""The one exception tree of swarmnet.

SwarmError                 base of everything swarmnet raises on purpose
├── ConfigError            a scenario or parameter is invalid (CLI exit code 2)
├── TransportError         the bus below (Zenoh) failed; wraps the library's own error
├── CodecError             a payload could not be decoded or failed validation
├── SafetyError            the run failed its own safety checks (CLI exit code 1;
│                          raised by ``evaluation.check_safety`` after metrics.json is written)
└── NumericalError         a simulated state became non-finite
"""

from __future__ import annotations


class SwarmError(Exception):
    """Base class of every error swarmnet raises deliberately."""


class ConfigError(SwarmError):
    """A scenario file, an override or a parameter is invalid.

    The message names the key path and the offending value, e.g.
    ``swarm.separation.distance: must be > 0, got -1``.
    """


class TransportError(SwarmError):
    """The transport below (Zenoh) failed to open, publish or subscribe."""


class CodecError(SwarmError):
    """A message payload could not be decoded or failed validation."""


class SafetyError(SwarmError):
    """The run violated its own safety checks (collision, penetration)."""


class NumericalError(SwarmError):
    """A simulated state (dynamics, controller, solver) became NaN or infinite."""
