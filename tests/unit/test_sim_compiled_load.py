"""Loading numba for the simulator's families costs a short run only what they use.

numba's first compile or cache load imports ``scipy.linalg`` (for BLAS) and cffi's parser,
which no family uses (``swarmnet.sim.compiled.UNUSED_BY_FAMILIES``): ``numba_ready`` loads
numba without them, and they stay importable afterwards.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarmnet.sim import compiled

ROOT = Path(__file__).resolve().parents[2]

PROBE = """
import json, sys
import numpy as np
from swarmnet.core.params import SwarmParams
from swarmnet.sim import flock_compiled
flock = flock_compiled.make(3, None, None, (0.0, 50.0), SwarmParams())
loaded = sorted(m for m in ("scipy", "cffi") if m in sys.modules)
import scipy.linalg, cffi  # still importable after numba loaded without them
after = sys.modules["scipy"] is not None
print(json.dumps({"made": flock is not None, "loaded": loaded, "after": after}))
"""


@pytest.mark.skipif(not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0")
def test_numba_loads_its_kernels_without_scipy_and_cffi() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=ROOT,
        env=dict(os.environ),
        capture_output=True,
        text=True,
        timeout=300,
        start_new_session=True,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report == {"made": True, "loaded": [], "after": True}
