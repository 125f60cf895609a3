"""``RecordLists`` hands the loop before's lists over again only when they are the same: a
recording is byte for byte the one built afresh every loop."""

from __future__ import annotations

from pathlib import Path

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
