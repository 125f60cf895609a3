"""The suite's hypothesis profiles (tests/conftest.py): derandomized in CI, random elsewhere."""

from __future__ import annotations

from conftest import hypothesis_profile
from hypothesis import settings
from probes import probe_json


def test_ci_is_chosen_by_the_ci_variable_and_can_be_overridden() -> None:
    assert hypothesis_profile({}) == "default"
    assert hypothesis_profile({"CI": "true"}) == "ci"
    assert hypothesis_profile({"CI": "1"}) == "ci"
    for off in ("", "0", "false", "False", "no"):
        assert hypothesis_profile({"CI": off}) == "default", off
    assert hypothesis_profile({"CI": "true", "HYPOTHESIS_PROFILE": "default"}) == "default"
    assert hypothesis_profile({"HYPOTHESIS_PROFILE": "ci"}) == "ci"


def test_the_ci_profile_is_derandomized_without_database_or_deadline() -> None:
    ci = settings.get_profile("ci")
    assert ci.derandomize and ci.database is None and ci.deadline is None
    # The default stays random: developers keep finding new cases.
    assert not settings.get_profile("default").derandomize


def loaded_profile(ci: str | None) -> dict[str, object]:
    """What a test module sees after conftest loaded the profile for ``CI=ci``: the default
    settings and a per-test ``@settings(max_examples=...)`` built on them; and whether every
    ``swarmnet`` and ``cli`` module is imported by then."""
    script = (
        "import json, pkgutil, sys\n"
        "sys.path.insert(0, 'tests')\n"
        "import conftest\n"
        "before = set(sys.modules)\n"
        "import cli, swarmnet\n"
        "from hypothesis import settings\n"
        "s = settings(max_examples=7)\n"
        "names = [m.name for p in (swarmnet, cli)\n"
        "         for m in pkgutil.walk_packages(p.__path__, p.__name__ + '.')\n"
        "         if not m.name.endswith('.__main__')]\n"
        "print(json.dumps([settings.default.derandomize, s.derandomize, s.max_examples,"
        " s.database is None, len(names) > 150 and before.issuperset(names)]))"
    )
    default, per_test, examples, no_db, all_imported = probe_json(
        script, env={"CI": ci, "HYPOTHESIS_PROFILE": None}
    )
    return {
        "default": default,
        "per_test": per_test,
        "examples": examples,
        "no_db": no_db,
        "all_imported": all_imported,
    }


def test_conftest_loads_the_ci_profile_only_in_ci() -> None:
    """In CI also every project module first (``conftest.import_the_project``), so
    hypothesis's local constants, and with them the examples, are the same whichever tests a
    worker ran before."""
    assert loaded_profile("true") == {"default": True, "per_test": True, "examples": 7,
                                      "no_db": True, "all_imported": True}  # fmt: skip
    assert loaded_profile(None) == {"default": False, "per_test": False, "examples": 7,
                                    "no_db": False, "all_imported": False}  # fmt: skip
