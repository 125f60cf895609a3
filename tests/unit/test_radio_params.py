"""The radio's parameters: validation messages that name the field, tables to parameters,
plain field types, and the purity of the channel model's modules."""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from pathlib import Path

import pytest

from swarmnet.core import validate as core_validate
from swarmnet.radio import channel as model
from swarmnet.radio import draws as radio_draws
from swarmnet.radio import links as radio_links
from swarmnet.radio import params as radio_params
from swarmnet.radio.params import RadioParams, params_from_mapping


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: radio_params.LossParams(iid_p=1.5), "iid_p: must be in [0, 1], got 1.5"),
        (lambda: radio_params.LossParams(iid_p=math.nan), "iid_p: must be in [0, 1], got nan"),
        (lambda: RadioParams(range_m=0.0), "range_m: must be > 0, got 0.0"),
        (lambda: RadioParams(model="cone"), "model: must be one of disk, quadratic, ramp"),
        (
            lambda: radio_params.DelayParams(jitter="pareto"),
            "jitter: must be one of none, uniform, normal",
        ),
        (
            lambda: radio_params.DelayParams(base_s=-0.1),
            "base_s: must be a finite number >= 0, got -0.1",
        ),
        (
            lambda: radio_params.BurstParams(mean_burst_len=0.5),
            "mean_burst_len: must be finite and >= 1",
        ),
        (
            lambda: radio_params.BurstParams(bad_fraction=0.9, mean_burst_len=2.0),
            "bad_fraction: must be in",
        ),
        (lambda: radio_params.QueueParams(capacity=0), "capacity: must be >= 1, got 0"),
        (lambda: radio_params.PathLossParams(per_curve="table"), "table_per: must have as many"),
        (
            lambda: radio_params.PathLossParams(
                per_curve="table", table_snr_db=(1.0, 0.0), table_per=(0.0, 1.0)
            ),
            "table_snr_db: must be strictly increasing",
        ),
        (
            lambda: RadioParams(model="ramp", loss=radio_params.LossParams(ramp_start_m=60.0)),
            "loss.ramp_start_m: must be < range_m (50.0), got 60.0",
        ),
    ],
)
def test_validation_names_the_field_and_value(build: Callable[[], object], message: str) -> None:
    with pytest.raises(ValueError) as err:
        build()
    assert str(err.value).startswith(message)


def test_params_from_mapping_nested_and_dotted() -> None:
    params = params_from_mapping(
        {
            "model": "ramp",
            "range_m": 40,
            "loss": {"ramp_start_m": 10, "iid_p": 0.1},
            "delay.jitter": "uniform",
            "delay.jitter_s": 0.02,
            "pathloss": {"per_curve": "table", "table_snr_db": [0, 10], "table_per": [1, 0]},
        }
    )
    assert params.range_m == 40.0 and isinstance(params.range_m, float)
    assert params.loss == radio_params.LossParams(iid_p=0.1, ramp_start_m=10.0)
    assert params.delay.jitter == "uniform" and params.delay.jitter_s == 0.02
    assert params.pathloss.table_per == (1.0, 0.0)
    assert params_from_mapping({}) == RadioParams()
    bad: list[tuple[dict[str, object], str]] = [
        ({"rnage_m": 1}, "rnage_m: unknown key"),
        ({"delay.bse_s": 1}, "delay.bse_s: unknown key"),
        ({"delay": 3}, "delay: must be a table, got 3"),
        ({"range_m": "far"}, "range_m: must be a number, got 'far'"),
        ({"delay.fifo": 1}, "delay.fifo: must be true or false, got 1"),
        ({"queue.capacity": 2.5}, "queue.capacity: must be an integer, got 2.5"),
        ({"queue": {"capacity": 0}}, "queue.capacity: must be >= 1, got 0"),
        ({"foo.bar": 1}, "foo.bar: unknown key"),
    ]
    for table, message in bad:
        with pytest.raises(ValueError) as err:
            params_from_mapping(table)
        assert str(err.value).startswith(message), table


def test_parameter_fields_are_plain_types_only() -> None:
    def check(obj: object) -> None:
        for name, value in vars(obj).items():
            if type(value) in (
                radio_params.LossParams,
                radio_params.PathLossParams,
                radio_params.BurstParams,
                radio_params.DelayParams,
                radio_params.QueueParams,
            ):
                check(value)
            else:
                assert type(value) in (float, int, bool, str, tuple), name

    check(RadioParams())


PURE_RADIO = {
    "swarmnet.radio.params",
    "swarmnet.radio.draws",
    "swarmnet.radio.links",
    "swarmnet.core.validate",
}
"""The channel model's own modules (and the shared parameter checks it uses); each is checked
here too (numpy computes, it does no I/O)."""


@pytest.mark.parametrize(
    "module",
    [model, radio_params, radio_draws, radio_links, core_validate],
    ids=lambda m: m.__name__,
)
def test_model_module_is_pure(module: object) -> None:
    path = Path(module.__file__)  # type: ignore[attr-defined]
    tree = ast.parse(path.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            for alias in node.names:  # ``from swarmnet.radio import draws`` names the module
                name = f"{node.module}.{alias.name}"
                imported.add(name if name in PURE_RADIO else node.module or "")
    top = {name.split(".")[0] for name in imported - PURE_RADIO}
    allowed = {"__future__", "bisect", "collections", "dataclasses", "hashlib", "math", "random"}
    allowed |= {"typing", "types", "numpy"}
    assert top <= allowed, top - allowed
    assert "print(" not in path.read_text()
