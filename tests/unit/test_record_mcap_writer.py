"""``swarmnet.record`` imports ``mcap.writer`` without ``importlib.metadata``, and leaves the
module as a plain import would (the same version and library string)."""

from __future__ import annotations

import json
import subprocess
import sys

PROBE = """
import json, sys
import swarmnet.record
import mcap.writer
before = "importlib.metadata" in sys.modules
import importlib.metadata  # the real one: the stand-in is gone
print(json.dumps({
    "metadata_before": before,
    "identifier": mcap.writer.LIBRARY_IDENTIFIER,
    "default": mcap.writer.Writer.start.__defaults__[1],
    "version": mcap.writer.__version__,
    "real": importlib.metadata.version("mcap"),
}))
"""


def test_mcap_writer_without_importlib_metadata() -> None:
    done = subprocess.run(
        [sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=60, check=True
    )
    report = json.loads(done.stdout)
    assert report["metadata_before"] is False
    assert report["version"] == report["real"]
    assert report["identifier"] == report["default"] == f"mcap-python/{report['real']}"
