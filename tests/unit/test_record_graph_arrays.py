"""``ArrayRadioGraph`` on the graphs a flock makes: symmetric tables, every UAV linked, a few
links not heard or lost; the same text as ``RadioGraph`` (the definition), loop after loop."""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from swarmnet.radio_graph import RadioGraph
from swarmnet.record.graph_arrays import ArrayRadioGraph
from swarmnet.record.link_keys import IdLists, as_arrays
from swarmnet.record.loop_text import points


@pytest.mark.parametrize("seed", range(4))
def test_a_flock_graph_is_what_radio_graph_writes(seed: int) -> None:
    rng = random.Random(seed)
    n = 60
    ids = sorted(rng.sample(range(5000), n))
    position = np.array([[rng.uniform(0, 40), rng.uniform(0, 40), 5.0] for _ in ids])
    reference, arrays, shared = RadioGraph(), ArrayRadioGraph(), ArrayRadioGraph()
    kinds, heard_all = set(), 0
    for loop in range(12):
        position += np.array([[rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0] for _ in ids])
        close = np.linalg.norm(position[:, None] - position[None], axis=2) < 15.0
        np.fill_diagonal(close, True)  # a table holding its own UAV is dropped as well
        table = {u: [ids[j] for j in np.flatnonzero(close[k])] for k, u in enumerate(ids)}
        if loop % 3 == 1:  # one way: one UAV drops one neighbour
            u = ids[rng.randrange(n)]
            table[u] = table[u][1:]
        heard = {u: [v for v in vs if rng.random() < 0.98] for u, vs in table.items()}
        if loop % 4 == 2:
            heard = {u: list(vs) for u, vs in table.items()}  # everything heard
        ns = 10**18 + loop * 100_000_000
        known = {u: tuple(p) for u, p in zip(ids, position.tolist(), strict=True)}
        want = reference.loop(ns, known, table, heard)
        got = arrays.loop(
            ns,
            np.asarray(ids, np.int64),
            points(position),
            IdLists.from_mapping(table),
            IdLists.from_mapping(heard),
            lambda known=known: known,
        )
        assert got == want, loop
        # As the recorder passes them: heard equal to the table is the table itself.
        table_lists, heard_lists = as_arrays(table, heard)
        heard_all += heard_lists is table_lists
        got = shared.loop(
            ns,
            np.asarray(ids, np.int64),
            points(position),
            table_lists,
            heard_lists,
            lambda known=known: known,
        )
        assert got == want, loop
        for e in json.loads(got)["entities"]:
            kinds |= {len(line["indices"]) > 0 for line in e["lines"]}
    assert kinds == {True, False}  # some line lists were empty, some drawn
    assert 0 < heard_all < 12  # both paths taken
