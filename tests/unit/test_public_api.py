"""The public API: what ``swarmnet`` exports, that it works, and that it stays light."""

from __future__ import annotations

import ast
from pathlib import Path

from probes import probe_json

import swarmnet

ROOT = Path(__file__).resolve().parents[2]


def test_every_exported_name_resolves_and_a_script_can_simulate() -> None:
    assert sorted(dir(swarmnet)) == sorted(swarmnet.__all__)
    for name in swarmnet.__all__:
        assert getattr(swarmnet, name) is not None, name
    scenario = swarmnet.load_scenario(ROOT / "worlds" / "nav_planar_5.toml", duration_s=1.0)
    result = swarmnet.simulate(scenario)
    assert isinstance(result, swarmnet.SimResult)
    assert result.metrics["loops"] == scenario.loops
    assert issubclass(swarmnet.ConfigError, swarmnet.SwarmError)


def test_importing_the_core_does_not_load_the_runners() -> None:
    script = (
        "import json, sys, swarmnet.core.flocking\n"
        "print(json.dumps(sorted(m for m in sys.modules"
        " if m.split('.')[0] == 'mcap' or m in ('swarmnet.sim', 'swarmnet.record'))))"
    )
    assert probe_json(script) == []


def test_py_typed_is_shipped() -> None:
    assert (ROOT / "swarmnet" / "py.typed").is_file()
    assert 'swarmnet = ["py.typed"]' in (ROOT / "pyproject.toml").read_text()


def undocumented(path: Path) -> list[str]:
    """Public classes and functions (module level, and methods of public classes) without a
    docstring."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    missing: list[str] = []

    def visit(body: list[ast.stmt], prefix: str) -> None:
        for node in body:
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                overload = any(
                    isinstance(d, ast.Name) and d.id == "overload" for d in node.decorator_list
                )
                public = not node.name.startswith("_") and not overload
                if public and ast.get_docstring(node) is None:
                    missing.append(f"{path.relative_to(ROOT)}:{node.lineno} {prefix}{node.name}")
                if public and isinstance(node, ast.ClassDef):
                    visit(node.body, f"{node.name}.")

    visit(tree.body, "")
    return missing


DOCSTRING_EXEMPT: tuple[str, ...] = ()
"""Files left out of the docstring check (none: every public definition of ``swarmnet`` and
``cli`` has one)."""


def docstring_debt(where: tuple[str, ...] = ("swarmnet", "cli")) -> list[str]:
    """Every public definition without a docstring below ``where`` (exempt files left out)."""
    paths = []
    for w in where:
        path = ROOT / w
        paths += [path] if path.suffix == ".py" else sorted(path.rglob("*.py"))
    exempt = {ROOT / e for e in DOCSTRING_EXEMPT}
    return [m for p in paths if p not in exempt for m in undocumented(p)]


def test_every_public_definition_has_a_docstring() -> None:
    """A new public class or function anywhere in ``swarmnet`` or ``cli`` needs a docstring."""
    assert docstring_debt() == []


def test_the_exempt_files_exist_and_still_owe_docstrings() -> None:
    # An exemption that is no longer needed (the file documented, moved or gone) must be
    # removed, not kept as a hole in the check.
    for e in DOCSTRING_EXEMPT:
        assert (ROOT / e).is_file(), e
        assert undocumented(ROOT / e), f"{e} is fully documented: remove it from the exemption"


def test_the_docstring_check_finds_a_missing_one(tmp_path: Path) -> None:
    global ROOT
    module = tmp_path / "m.py"
    module.write_text(
        'def shown(): pass\n\ndef _hidden(): pass\n\nclass K:\n    """K."""\n'
        "    def method(self): pass\n"
    )
    root, ROOT = ROOT, tmp_path
    try:
        assert undocumented(module) == ["m.py:1 shown", "m.py:7 K.method"]
    finally:
        ROOT = root
