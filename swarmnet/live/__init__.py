"""Live views of a running swarm: the recording's channels, streamed while they are written.

``tee.TeeWriter`` hands every channel and message that ``RunRecorder`` writes to a
``LiveSink`` as well; ``foxglove.FoxgloveSink`` is the sink that serves them over the Foxglove
WebSocket protocol (``swarm run/sim --foxglove``, needs the ``foxglove`` extra).
"""
