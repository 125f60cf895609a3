"""The recorder's end (issue 13, point 6): it ends by itself at the end of a run even when a
UAV's last truths never came, and a router restart mid-run (every token gone) does not end it.

Driven through its inbox (what its Zenoh handlers put there), no Zenoh."""

from __future__ import annotations

import time
from pathlib import Path

from swarmnet.config import load_scenario
from swarmnet.exit_codes import EXIT_OK
from swarmnet.record import read_run
from swarmnet.runtime.recorder import RecordConfig, RecorderProcess, _Gone
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import TruthState

WORLD = Path(__file__).resolve().parents[2] / "worlds" / "nav_3d_5.toml"


def _recorder(tmp_path: Path, **config: float) -> RecorderProcess:
    scenario = load_scenario(WORLD, overrides=["duration_s=2"])
    cfg = RecordConfig("r", tmp_path / "run", clock="lockstep", **config)  # type: ignore[arg-type]
    return RecorderProcess(scenario, MemoryBus(), cfg)  # type: ignore[arg-type]


def _truth(uid: int, k: int) -> TruthState:
    return TruthState(uid, k, 0.1 * (k + 1), (float(uid), 0.0, 5.0), (0.0, 0.0, 0.0))


def test_the_recorder_ends_soon_when_a_uav_never_sent_its_last_loops(tmp_path: Path) -> None:
    rec = _recorder(tmp_path)
    ids = rec.scenario.uav_ids
    loops = rec.scenario.loops
    for k in range(loops):
        for uid in ids:
            # The last UAV skipped (or died in) its last 3 loops; another lost loop 5 on the way.
            if (uid == ids[-1] and k >= loops - 3) or (uid == ids[0] and k == 5):
                continue
            rec.inbox.put(_truth(uid, k))
    for uid in ids:
        rec.inbox.put(_Gone(uid))
    t0 = time.monotonic()
    assert rec._loop() == EXIT_OK
    took = time.monotonic() - t0
    # Well within the launcher's 3 s wait (was: all_gone_s, 10 s, then a SIGTERM).
    assert took < 2.0, took
    rec._flush(rec._open(None), everything=True)
    assert rec._recorder is not None
    rec._recorder.close()
    data = read_run(tmp_path / "run" / "run.mcap")
    assert len(data.loops) == loops
    assert rec.written == loops


def test_a_uav_that_sent_its_last_loop_holds_no_earlier_loop_back(tmp_path: Path) -> None:
    rec = _recorder(tmp_path)
    ids, loops = rec.scenario.uav_ids, rec.scenario.loops
    for k in range(loops):
        for uid in ids:
            if not (uid == ids[0] and k == loops - 4):  # lost on the way, never to come
                rec.inbox.put(_truth(uid, k))
    t0 = time.monotonic()
    assert rec._loop() == EXIT_OK  # every loop written, no token needed
    assert time.monotonic() - t0 < 1.0
    assert rec.next_loop == loops
    assert rec._recorder is not None
    rec._recorder.close()


def test_every_token_gone_mid_run_is_a_router_restart_not_the_end(tmp_path: Path) -> None:
    rec = _recorder(tmp_path, all_gone_s=1.5)
    for k in range(5):  # mid-run: nobody has reported the last loop
        for uid in rec.scenario.uav_ids:
            rec.inbox.put(_truth(uid, k))
    for uid in rec.scenario.uav_ids:
        rec.inbox.put(_Gone(uid))
    t0 = time.monotonic()
    assert rec._loop() == EXIT_OK
    assert time.monotonic() - t0 >= 1.5  # waited all_gone_s, not end_quiet_s
    assert rec._recorder is not None
    rec._recorder.close()
