"""Layers in one direction: core <- transport <- radio <- scenario/record <- sim/runtime <- cli.

Parses the imports of every module (at the top and inside functions) and checks that none
reaches a higher layer, that the packages form no cycle, and that a UAV process loads no
``mcap``, ``matplotlib`` or ``rich``. ``docs/design.md`` ("Layers") shows the same table.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from pathlib import Path

import pytest
from probes import probe_json

ROOT = Path(__file__).resolve().parents[2]

LAYERS: tuple[tuple[str, ...], ...] = (
    ("swarmnet.errors", "swarmnet.exit_codes", "swarmnet.core"),
    ("swarmnet.transport",),
    ("swarmnet.radio",),
    (
        "swarmnet.scenario",
        "swarmnet.faults",
        "swarmnet.toml_table",
        "swarmnet.config",
        "swarmnet.node",
        "swarmnet.evaluation",
        "swarmnet.evaluator",
        "swarmnet.reach_edges",
        "swarmnet.record",
        "swarmnet.segments",
        "swarmnet.radio_graph",
        "swarmnet.live",
        "swarmnet.aot_modules",
    ),
    (
        "swarmnet.sim",
        "swarmnet.dashboard",
        "swarmnet.replay",
        "swarmnet.runtime",
        "swarmnet.plot",
        "swarmnet.radio_figure",
        "swarmnet.sweep",
        "swarmnet.sweep_results",
        "swarmnet.sweep_figure",
        "swarmnet",
    ),
    ("cli",),
)
"""Layer k may import layers 0..k. ``swarmnet`` itself (the public API) sits with the runners:
its ``__init__`` imports lazily, so importing ``swarmnet.core`` does not load the runners."""

HEAVY = ("mcap", "matplotlib", "rich")
"""What a UAV process must not load: the recorder, the plots and the dashboard need them."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def project_modules() -> dict[str, Path]:
    return {
        module_name(p): p
        for package in ("swarmnet", "cli")
        for p in sorted((ROOT / package).rglob("*.py"))
    }


def imports_of(source: str, known: Iterable[str]) -> set[str]:
    """Every project module ``source`` imports, wherever the import statement stands."""
    known = set(known)
    found: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in known else node.module)
    return {m for m in found if m.split(".")[0] in ("swarmnet", "cli")}


def layer_of(module: str) -> int:
    """The layer of ``module``: the one whose longest prefix matches."""
    best, rank = -1, -1
    for k, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            # The root stands for ``swarmnet/__init__.py`` alone, not for what lies below it.
            below = module.startswith(prefix + ".") and prefix != "swarmnet"
            if (module == prefix or below) and len(prefix) > best:
                best, rank = len(prefix), k
    if rank < 0:
        raise KeyError(f"{module}: in no layer (add it to LAYERS and docs/design.md)")
    return rank


def package_of(module: str) -> str:
    """The node of the package graph: ``swarmnet.<sub>`` for swarmnet, ``cli`` for the CLI."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "swarmnet" and len(parts) > 1 else parts[0]


def upward_imports(modules: dict[str, str]) -> list[str]:
    """``importer -> imported`` for every import of a higher layer."""
    known = set(modules)
    return sorted(
        f"{name} (layer {layer_of(name)}) -> {dep} (layer {layer_of(dep)})"
        for name, source in modules.items()
        for dep in imports_of(source, known)
        if layer_of(dep) > layer_of(name)
    )


def package_cycles(modules: dict[str, str]) -> list[list[str]]:
    """The cycles of the package graph (each once, as a path that returns to its start)."""
    known = set(modules)
    graph: dict[str, set[str]] = {}
    for name, source in modules.items():
        src = package_of(name)
        for dep in imports_of(source, known):
            if package_of(dep) != src and package_of(dep) != "swarmnet":
                graph.setdefault(src, set()).add(package_of(dep))
    cycles: list[list[str]] = []
    seen: set[frozenset[str]] = set()

    def walk(node: str, path: list[str]) -> None:
        for nxt in sorted(graph.get(node, ())):
            if nxt in path:
                cycle = path[path.index(nxt) :] + [nxt]
                if frozenset(cycle) not in seen:
                    seen.add(frozenset(cycle))
                    cycles.append(cycle)
            else:
                walk(nxt, path + [nxt])

    for start in sorted(graph):
        walk(start, [start])
    return cycles


def sources() -> dict[str, str]:
    return {name: path.read_text(encoding="utf-8") for name, path in project_modules().items()}


def test_every_module_is_in_a_layer() -> None:
    unplaced = []
    for name in project_modules():
        try:
            layer_of(name)
        except KeyError as e:
            unplaced.append(str(e))
    assert unplaced == []


def test_no_module_imports_a_higher_layer() -> None:
    assert upward_imports(sources()) == []


def test_no_cycle_between_packages() -> None:
    assert package_cycles(sources()) == []


def test_the_checks_fail_on_a_forbidden_import() -> None:
    modules = sources()
    modules["swarmnet.runtime.launcher"] += "\nfrom cli.dashboard import cmd_dash\n"
    modules["swarmnet.transport.codec"] += "\nimport swarmnet.radio.relay\n"
    assert upward_imports(modules) == [
        "swarmnet.runtime.launcher (layer 4) -> cli.dashboard (layer 5)",
        "swarmnet.transport.codec (layer 1) -> swarmnet.radio.relay (layer 2)",
    ]
    modules["swarmnet.core.metrics"] = "def f():\n    from swarmnet.sim import simulate\n"
    assert "swarmnet.core.metrics (layer 0) -> swarmnet.sim (layer 4)" in upward_imports(modules)
    cycles = package_cycles(modules)
    assert ["cli", "swarmnet.runtime", "cli"] in cycles
    assert ["swarmnet.radio", "swarmnet.transport", "swarmnet.radio"] in cycles


_UAV_IMPORTS = """
import json, sys
import cli.main
from swarmnet.transport import zenoh

class Opened(Exception):
    pass

def no_network(*_args, **_kwargs):
    raise Opened  # everything is imported by the time the UAV opens its session

zenoh.ZenohBus.__init__ = no_network
try:
    cli.main.main(["uav", "nav_3d_5", "--id", "0", "--connect", "tcp/127.0.0.1:9", "--run", "x",
                   "--credentials", sys.argv[1], *sys.argv[2:]])
except Opened:
    pass
else:
    raise SystemExit("swarm uav never opened its bus")
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in %r)))
"""


@pytest.mark.parametrize("fidelity", ["kinematic", "multirotor"])
def test_a_uav_process_loads_no_recorder_plot_or_dashboard_library(
    fidelity: str, tmp_path: Path
) -> None:
    from swarmnet.runtime.credentials import create_run_credentials

    identity = create_run_credentials(tmp_path / "credentials", "x", [0]).identity_path("uav0")
    imported = probe_json(_UAV_IMPORTS % (HEAVY,), str(identity), "--fidelity", fidelity)
    assert imported == []
