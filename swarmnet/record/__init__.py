"""MCAP recording of a run: its format (``schema``), ``writer`` and ``reader``.

One run is one ``run.mcap``. Every message is JSON with a JSON-schema (``message_encoding="json"``,
schema encoding ``"jsonschema"``) because that is what Foxglove decodes and plots without plugins
(DESIGN §5). Log and publish times are ``epoch_ns`` plus the simulated time in nanoseconds: a
realtime ``swarm run`` passes the Unix time of its start, so the recording lines up with logs;
``swarm sim`` and lockstep runs use the fixed ``SIM_EPOCH_NS`` (2000-01-01T00:00:00Z), so the
same run still gives a byte-identical file.

Topics (full schemas in ``docs/formats.md``, "Recording (MCAP)"):

``/swarm/scenario``    one message at t = 0: the scenario description (also stored as metadata)
``/swarm/states``      one message per loop: true position, velocity and odometry of every UAV
``/swarm/neighbours``  one message per loop: each UAV's neighbour set
``/swarm/events``      collisions, joins, losses, rejected messages, ...
``/swarm/scene``       one ``foxglove.SceneUpdate`` at t = 0: obstacles and goal for the 3D panel
``/swarm/radio``       ``foxglove.SceneUpdate`` per loop: the radio graph (``swarmnet.radio_graph``)
``/swarm/radio_stats`` the radio's counters, about once a second
``/uav/<id>/pose``     ``foxglove.PoseInFrame`` per UAV and loop, heading along the velocity

A killed process leaves a file without summary or footer; ``read_run`` reads every chunk whose
CRC checks and stops there (``swarmnet.record.writer`` says how often the writer flushes).
"""

from typing import TYPE_CHECKING, Any

# mcap_writer first: it imports mcap.writer without importlib.metadata.
from swarmnet.record import mcap_writer, schema  # noqa: F401
from swarmnet.record.schema import *  # noqa: F403 (the format's names: schema.__all__)
from swarmnet.record.writer import RunRecorder

if TYPE_CHECKING:
    from swarmnet.record.reader import RunData, read_run

__all__ = ["RunData", "RunRecorder", "read_run"]
__all__ += schema.__all__


def __getattr__(name: str) -> Any:
    """The reader on first use: a run that only records (``swarm sim --out``) never imports
    it or mcap's reader (~10 ms of start-up)."""
    if name in ("RunData", "read_run"):
        from swarmnet.record import reader

        return getattr(reader, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
