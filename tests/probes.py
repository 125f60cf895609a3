"""Import and behaviour probes: a snippet of Python run in a fresh interpreter.

What a test cannot see in its own process, which has imported half the project already: which
modules a command or an import loads (numba, scipy, osqp, rich, ...), what a process with
another environment (``SWARMNET_JIT``, ``PYTHONHASHSEED``, ``CI``) computes. One way to run them
for every test: the repository root as the working directory (so ``swarmnet``, ``cli`` and
``worlds/`` resolve as for ``swarm``), a session of its own, a timeout, and a failure that
shows the probe's stderr::

    out = probe("import sys, swarmnet.core.flocking; print('numba' in sys.modules)")
    modules = probe_json(PROBE, "sim", "forest9_3d", env={"SWARMNET_JIT": "0"})
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent


def probe(
    code: str,
    *args: str,
    env: Mapping[str, str | None] | None = None,
    timeout: float = 60.0,
) -> str:
    """The stdout of ``python -c CODE ARGS...``, which must exit 0 within ``timeout`` s.

    ``env``: changes to this process's environment (a value of ``None`` removes the name).
    """
    environ = dict(os.environ)
    for name, value in (env or {}).items():
        if value is None:
            environ.pop(name, None)
        else:
            environ[name] = value
    proc = subprocess.run(
        [sys.executable, "-c", code, *args],
        cwd=ROOT,
        env=environ,
        capture_output=True,
        text=True,
        timeout=timeout,
        start_new_session=True,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def probe_json(
    code: str,
    *args: str,
    env: Mapping[str, str | None] | None = None,
    timeout: float = 60.0,
) -> Any:
    """The JSON value of the last line ``python -c CODE ARGS...`` printed (see ``probe``);
    earlier lines (a command's own output) are ignored."""
    out = probe(code, *args, env=env, timeout=timeout)
    return json.loads(out.strip().splitlines()[-1])
