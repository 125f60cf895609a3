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
    settings and a per-test ``@settings(max_examples=...)`` built on them."""
    script = (
        "import json, sys\n"
        "sys.path.insert(0, 'tests')\n"
        "import conftest\n"
        "from hypothesis import settings\n"
        "s = settings(max_examples=7)\n"
        "print(json.dumps([settings.default.derandomize, s.derandomize, s.max_examples,"
        " s.database is None]))"
    )
    default, per_test, examples, no_db = probe_json(
        script, env={"CI": ci, "HYPOTHESIS_PROFILE": None}
    )
    return {"default": default, "per_test": per_test, "examples": examples, "no_db": no_db}


def test_conftest_loads_the_ci_profile_only_in_ci() -> None:
    assert loaded_profile("true") == {"default": True, "per_test": True, "examples": 7,
                                      "no_db": True}  # fmt: skip
    assert loaded_profile(None) == {"default": False, "per_test": False, "examples": 7,
                                    "no_db": False}  # fmt: skip
