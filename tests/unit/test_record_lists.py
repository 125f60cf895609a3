"""``RecordLists`` hands the loop before's lists over again only when they are the same: a
recording is byte for byte the one built afresh every loop."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder
from swarmnet.sim import record_lists, simulate

WORLDS = Path(__file__).resolve().parents[2] / "worlds"


@pytest.mark.parametrize(
    ("world", "uavs", "lossy", "reused"),
    [
        ("forest9_3d", None, False, True),
        ("split_merge", None, False, True),  # another lossless world, its own schedule
        ("nav_3d_5", 30, True, False),  # 20 % of the frames lost: heard sets change
    ],
)
def test_reused_lists_record_what_fresh_ones_do(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    world: str,
    uavs: int | None,
    lossy: bool,
    reused: bool,
) -> None:
    lossy_radio = ["radio.loss.iid_p=0.2"] if lossy else []
    scenario = load_scenario(
        WORLDS / f"{world}.toml", uavs=uavs, duration_s=12.0, overrides=lossy_radio
    )
    hits = 0
    of_loop = record_lists.RecordLists.of_loop

    def counted(self: record_lists.RecordLists, *args: object) -> object:
        nonlocal hits
        before = self._lists
        out = of_loop(self, *args)  # type: ignore[arg-type]
        hits += out is before
        return out

    files, counts = [], []
    for check in (record_lists.CHECK_ENTRIES, -1):  # -1: never compared, built every loop
        monkeypatch.setattr(record_lists, "CHECK_ENTRIES", check)
        monkeypatch.setattr(record_lists.RecordLists, "of_loop", counted)
        path = tmp_path / f"{check}.mcap"
        with RunRecorder(path, scenario.meta()) as rec:
            simulate(scenario, recorder=rec)
        files.append(path.read_bytes())
        counts.append(hits)
        hits = 0
    assert files[0] == files[1]
    assert counts[1] == 0  # never compared: never reused
    if reused:
        assert counts[0] > 0.9 * scenario.loops  # a lossless flock: nearly every loop
    else:
        assert counts[0] < scenario.loops - 20  # lists that change are built again


def test_heard_lists_are_the_lexsorted_unique_pairs() -> None:
    """Whom each UAV heard: every accepted (receiver, sender) once, by receiver then sender
    id, in any order of arrival (what ``np.lexsort`` and a unique pass gave)."""
    rng = np.random.default_rng(7)
    for n in (1, 5, 40, 300):
        ids = sorted(rng.choice(10_000, n, replace=False).tolist())
        lists = record_lists.RecordLists(ids, np.asarray(ids, np.int64))
        for ordered in (True, False):
            m = int(rng.integers(0, 4 * n * n // 3 + 2))
            receiver = np.sort(rng.integers(0, n, m)) if ordered else rng.integers(0, n, m)
            sender = rng.integers(0, n, m)
            if ordered:  # by receiver, then sender (what a lossless radio delivers)
                by = np.lexsort((sender, receiver))
                receiver, sender = receiver[by], sender[by]
            accepted = rng.random(m) < 0.8
            key, counts = np.zeros(0, np.int64), np.zeros(n, np.int64)
            _, heard = lists.of_loop(key, n, counts, receiver, sender, accepted)
            want: dict[int, list[int]] = {u: [] for u in ids}
            for r, s in sorted({(int(r), ids[s]) for r, s, a in
                                zip(receiver, sender, accepted, strict=True) if a}):  # fmt: skip
                want[ids[r]].append(s)
            assert heard.lists() == want
