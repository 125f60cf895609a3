"""The pure core imports no transport, runtime, clock or I/O module (DESIGN §2)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PURE = sorted((ROOT / "swarmnet" / "core").glob("*.py")) + [
    ROOT / "swarmnet" / "radio" / "params.py",
    ROOT / "swarmnet" / "radio" / "channel.py",
    ROOT / "swarmnet" / "radio" / "release.py",
    ROOT / "swarmnet" / "radio" / "schedule.py",
    ROOT / "swarmnet" / "node.py",
    ROOT / "swarmnet" / "scenario.py",
]
ALLOWED: dict[str, set[str]] = {
    # The node turns the wire messages (frozen dataclasses, no I/O) into the agent's inputs.
    "node.py": {"swarmnet.transport.messages"},
    # A scenario remembers the file it came from (a ``Path`` field; it opens nothing).
    "scenario.py": {"pathlib"},
    # The planners' OSQP extension, loaded without the osqp package, goes into sys.modules
    # (an import: it opens nothing itself).
    "mpc_osqp.py": {"sys"},
}

FORBIDDEN_MODULES = {
    "time", "datetime", "os", "sys", "io", "socket", "select", "selectors", "threading",
    "multiprocessing", "subprocess", "asyncio", "logging", "signal", "shutil", "tempfile",
    "pathlib", "zenoh", "msgpack", "mcap", "rich", "matplotlib", "swarmnet.transport",
    "swarmnet.runtime", "swarmnet.record", "swarmnet.sim", "swarmnet.config", "swarmnet.plot",
    "swarmnet.dashboard", "swarmnet.radio.relay", "cli",
}  # fmt: skip
FORBIDDEN_CALLS = {"open", "print", "input", "exec", "eval", "__import__"}


def imported_modules(tree: ast.AST) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def is_forbidden(module: str) -> bool:
    return any(module == f or module.startswith(f + ".") for f in FORBIDDEN_MODULES)


@pytest.mark.parametrize("path", PURE, ids=lambda p: str(p.relative_to(ROOT)))
def test_pure_module_imports_no_io(path: Path) -> None:
    tree = ast.parse(path.read_text(), filename=str(path))
    allowed = ALLOWED.get(path.name, set())
    bad = sorted(m for m in imported_modules(tree) if is_forbidden(m) and m not in allowed)
    assert not bad, f"{path.name} imports {bad}"
    calls = {
        n.func.id
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
    }
    assert not calls & FORBIDDEN_CALLS, f"{path.name} calls {sorted(calls & FORBIDDEN_CALLS)}"


def test_the_check_can_fail() -> None:
    tree = ast.parse("import time\nfrom swarmnet.transport import codec\nopen('x')\n")
    assert {m for m in imported_modules(tree) if is_forbidden(m)} == {
        "time",
        "swarmnet.transport",
    }


def test_every_core_module_is_checked() -> None:
    assert len(PURE) >= 10
    assert {"node.py", "scenario.py"} <= {p.name for p in PURE}
