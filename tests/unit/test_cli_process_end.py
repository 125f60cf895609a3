"""The installed ``swarm`` script ends as ``python -m cli`` does: its code, its output flushed,
and no interpreter finalization (0.2-0.4 s after a ``swarm sim`` with numba loaded)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# What pip writes for ``swarm = "cli.main:main"``, plus an exit hook that says if it ran.
SCRIPT = """\
import atexit
import sys
from cli.main import main
atexit.register(lambda: print("finalized", flush=True))
if __name__ == "__main__":
    sys.exit(main())
"""


def run_script(tmp_path: Path, name: str, *args: str) -> subprocess.CompletedProcess[str]:
    script = tmp_path / name
    script.write_text(SCRIPT, encoding="utf-8")
    return subprocess.run(
        [sys.executable, str(script), *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        start_new_session=True,
    )


@pytest.mark.parametrize(
    ("args", "code"), [(("check", "worlds/nav_3d_5.toml"), 0), (("check", "nowhere.toml"), 2)]
)
def test_the_swarm_script_ends_with_its_code_and_output_without_finalizing(
    tmp_path: Path, args: tuple[str, ...], code: int
) -> None:
    proc = run_script(tmp_path, "swarm", *args)
    assert proc.returncode == code, proc.stderr
    assert "finalized" not in proc.stdout
    assert ("ok" in proc.stdout) if code == 0 else ("error" in proc.stderr)


def test_main_called_by_other_code_returns_its_code(tmp_path: Path) -> None:
    """Anything else that calls ``main`` (tests, benchmarks, ``python -m cli`` itself) gets
    the code back and its interpreter ends as usual."""
    proc = run_script(tmp_path, "not-swarm", "check", "worlds/nav_3d_5.toml")
    assert proc.returncode == 0, proc.stderr
    assert "ok" in proc.stdout and "finalized" in proc.stdout
