"""The recorder's compiled twins (``swarmnet.record.text_compiled``) write what the numpy path
writes, byte for byte: the graph's link split and the ids' text, on the arrays a large loop
has (symmetric tables, a few one-way links, ids up to 4 and 5 digits, empty lists), and the
recorder takes them only when the simulator installs them."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from probes import probe

from swarmnet.record import link_keys, numbers, text_compiled
from swarmnet.sim import compiled, record_compiled

pytestmark = pytest.mark.skipif(
    not compiled.enabled(), reason="numba is not installed or SWARMNET_JIT=0"
)


def _numpy_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(text_compiled, "kernel", lambda name: None)


@pytest.fixture(autouse=True)
def _twins_installed() -> Iterator[None]:
    assert record_compiled.install()
    yield
    text_compiled.uninstall()


def _directed_keys(rng: np.random.Generator, m: int, e: int, one_way: float) -> np.ndarray:
    a = rng.integers(0, m, e)
    b = rng.integers(0, m, e)
    keep = a != b
    a, b = a[keep], b[keep]
    back = rng.random(len(a)) >= one_way  # most links heard both ways, as in a flock
    src = np.concatenate([a, b[back]])
    dst = np.concatenate([b, a[back]])
    return np.unique((src << link_keys.SHIFT) | dst)


@pytest.mark.parametrize(("seed", "one_way"), [(0, 0.0), (1, 0.01), (2, 0.3), (3, 1.0)])
def test_split_twin_is_the_numpy_split(
    seed: int, one_way: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    m = 1000
    keys = _directed_keys(rng, m, 60_000, one_way)
    twin = compiled.twins_once(text_compiled.FAMILY)
    assert twin is not None
    got = twin["split_links"](keys, m)
    _numpy_only(monkeypatch)
    want = link_keys.split(keys, m)
    for g, w in zip(got, want, strict=True):
        assert g.dtype == w.dtype == np.int64
        assert g.tobytes() == w.tobytes()
    if one_way > 0:
        assert len(want[1]) > 0  # the one-way branch was taken
    assert len(want[0]) > 0 or one_way == 1.0


@pytest.mark.parametrize(("seed", "top"), [(0, 10), (1, 1000), (2, 10_000), (3, 99_999)])
@pytest.mark.parametrize("starts", [True, False])
def test_ids_text_twin_is_the_numpy_text(
    seed: int, top: int, starts: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    values = rng.integers(0, top, 20_000)
    values[:3] = (0, top - 1, 0)
    got = numbers.int_text(values, starts=starts)
    assert text_compiled.kernel("table_text") is not None  # the twin ran
    _numpy_only(monkeypatch)
    want = numbers.int_text(values, starts=starts)
    assert got[0] == want[0]
    assert got[1].dtype == want[1].dtype and got[1].tobytes() == want[1].tobytes()
    assert got[0] == b"".join(b"%d," % v for v in values.tolist())


def test_the_recorder_takes_the_twins_only_where_numba_is_loaded() -> None:
    """A fresh process (a UAV process, ``swarm record``, a small run): ``kernel`` is None
    (the numpy path) until the simulator installs the twins, and numba is not imported."""
    code = (
        "import sys\n"
        "from swarmnet.record import text_compiled\n"
        "print(text_compiled.kernel('split_links') is None, 'numba' in sys.modules)\n"
    )
    assert probe(code).split() == ["True", "False"]


@pytest.mark.parametrize(("seed", "shuffled", "unknown"), [(0, False, 0.0), (1, True, 0.05)])
def test_directed_and_contains_twins_are_the_numpy_ones(
    seed: int, shuffled: bool, unknown: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    known = np.unique(rng.integers(0, 5000, 900))
    owners = np.union1d(known[::2], rng.integers(0, 5000, 100))  # some not known
    lists = {}
    for u in owners.tolist():
        ids = rng.choice(known, rng.integers(0, 60), replace=False)
        ids = ids if shuffled else np.sort(ids)
        extra = rng.integers(5000, 6000, int(unknown * len(ids)))  # ids not known
        lists[u] = [*ids.tolist(), *extra.tolist(), u]  # and itself: dropped
    table = link_keys.IdLists.from_mapping(lists)
    rank = link_keys.Ranks(known, table.owners, table.ids)
    m = len(known)
    got = link_keys.directed(table, rank)
    values = _directed_keys(rng, m, 30_000, 0.2)
    got_in = link_keys.contains(got, values, m)
    assert text_compiled.kernel("directed_keys") is not None
    _numpy_only(monkeypatch)
    want = link_keys.directed(table, rank)
    assert len(want) > text_compiled.MIN_COMPILED
    assert got.dtype == want.dtype and got.tobytes() == want.tobytes()
    want_in = link_keys.contains(want, values, m)
    assert got_in.dtype == want_in.dtype and got_in.tobytes() == want_in.tobytes()
    assert 0 < want_in.sum() < len(values)
