"""Faults: the schedule (``[[faults]]``, ``[supervision]``), injector, supervisor, verdict."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from cli.main import main
from swarmnet.config import load_scenario
from swarmnet.errors import ConfigError
from swarmnet.exit_codes import EXIT_INFRASTRUCTURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_SAFETY
from swarmnet.faults import FaultSpec, LostLinkParams, SupervisionParams, parse_faults
from swarmnet.runtime.children import Child
from swarmnet.runtime.fault_ctl import decode_request, encode_request
from swarmnet.runtime.faults import FaultInjector
from swarmnet.runtime.lost_link import LinkWatch, TruthBuffer
from swarmnet.runtime.supervisor import ServiceSupervisor
from swarmnet.runtime.verdict import (
    coverage,
    data_gaps,
    exit_code,
    fault_windows,
    infrastructure_failures,
)

WORLD = Path(__file__).resolve().parents[2] / "worlds" / "nav_3d_5.toml"

# ----------------------------------------------------------------------------- the schedule


def test_the_schedule_is_read_sorted_and_overridable() -> None:
    s = load_scenario(
        WORLD,
        overrides=[
            'faults=[{t_s=9.0, action="stop", target="uav2", duration_s=3.0},'
            ' {t_s=4.0, action="kill", target="radio"}]',
            "supervision.max_restarts=0",
        ],
    )
    assert [f.describe() for f in s.faults] == ["kill radio", "stop uav2 for 3 s"]
    assert s.supervision == SupervisionParams(max_restarts=0, backoff_s=0.5)
    assert load_scenario(WORLD).faults == ()


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        ([{"t_s": 1.0, "action": "explode", "target": "radio"}], "faults.0.action: must be one of"),
        ([{"t_s": 1.0, "action": "kill", "target": "moon"}], "faults.0.target: must be uav<K>"),
        ([{"t_s": 1.0, "action": "kill", "target": "uav9"}], "faults.0.target: no UAV 9"),
        ([{"t_s": 1.0, "action": "restart", "target": "uav1"}], "a dead UAV stays dead"),
        ([{"t_s": 1.0, "action": "stop", "target": "uav1"}], "faults.0.duration_s: stop needs"),
        ([{"t_s": 1.0, "action": "cpu_hog", "target": "radio", "duration_s": 1.0}], "'host'"),
        ([{"t_s": -1.0, "action": "kill", "target": "radio"}], "faults.0.t_s: must be >= 0"),
        ([{"t_s": 1.0, "action": "kill"}], "faults.0.target: required"),
        ([{"t_s": 1.0, "action": "kill", "target": "radio", "when": 2}], "faults.0.when: unknown"),
        ([{"t_s": "soon", "action": "kill", "target": "radio"}], "faults.0.t_s: must be a number"),
    ],
)
def test_a_bad_fault_names_the_key_and_the_value(
    faults: list[dict[str, object]], message: str
) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("*", r"\*")):
        parse_faults(faults, (0, 1, 2))


def test_swarm_check_and_set_exit_2_naming_the_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(
        WORLD.read_text() + '\n[[faults]]\nt_s = 5.0\naction = "kill"\ntarget = "moon"\n'
    )
    assert main(["check", str(bad)]) == 2
    assert "faults.0.target: must be uav<K>" in capsys.readouterr().err
    assert main(["sim", str(WORLD), "--set", "supervision.backoff_s=-1", "--quiet"]) == 2
    assert "supervision.backoff_s: must be in [0, 60], got -1.0" in capsys.readouterr().err
    good = tmp_path / "good.toml"
    good.write_text(
        WORLD.read_text() + '\n[[faults]]\nt_s = 5.0\naction = "kill"\ntarget = "radio"\n'
    )
    assert main(["check", str(good)]) == 0
    assert "1 fault(s)" in capsys.readouterr().out


def test_a_live_request_round_trips() -> None:
    spec = FaultSpec(0.0, "stop", "uav3", 2.5)
    assert decode_request(encode_request(7, spec)) == spec
    with pytest.raises(ValueError, match="action"):
        decode_request(encode_request(7, spec).__class__(7, 0.0, "fault_request", None, "x y 0"))


# ----------------------------------------------------------------------------- the injector


@dataclass
class _Targets:
    pids: dict[str, int]
    restarted: list[str] = field(default_factory=list)

    def pids_of(self, target: str) -> list[int]:
        return [self.pids[target]] if target in self.pids else []

    def restart(self, target: str) -> bool:
        self.restarted.append(target)
        return target in self.pids


def _state(pid: int) -> str:
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]


def test_stop_freezes_the_target_and_resumes_it_after_its_duration() -> None:
    proc = subprocess.Popen(["sleep", "30"], start_new_session=True)
    try:
        events: list[str] = []
        schedule = (FaultSpec(2.0, "stop", "uav1", 1.5), FaultSpec(5.0, "kill", "uav1"))
        inj = FaultInjector(schedule, _Targets({"uav1": proc.pid}), lambda _k, d: events.append(d))
        inj.poll(1.9)
        assert inj.records == [] and _state(proc.pid) != "T"
        inj.poll(2.0)
        time.sleep(0.1)
        assert _state(proc.pid) == "T"
        inj.poll(3.4)
        assert _state(proc.pid) == "T"
        inj.poll(3.5)
        time.sleep(0.1)
        assert _state(proc.pid) != "T"
        inj.poll(5.0)
        assert proc.wait(timeout=5) == -signal.SIGKILL
        assert [r.outcome for r in inj.records] == ["survived", "lost"]
        assert any("SIGCONT" in e for e in events)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)


def test_cpu_hog_busy_processes_end_by_themselves() -> None:
    inj = FaultInjector((FaultSpec(0.0, "cpu_hog", "host", 0.5),), _Targets({}), lambda *_: None)
    inj.cores = 2
    inj.poll(0.0)
    hogs = list(inj._hogs)
    assert len(hogs) == 2
    t0 = time.monotonic()
    for h in hogs:
        h.wait(timeout=10)
    assert time.monotonic() - t0 < 5
    inj.close()


def test_outcomes_follow_what_became_of_the_target() -> None:
    targets = _Targets({"radio": os.getpid(), "router": os.getpid()})
    inj = FaultInjector((), targets, lambda *_: None)
    inj.apply(FaultSpec(0.0, "restart", "radio"), 1.0, "schedule")
    inj.target_recovered("radio")
    inj.apply(FaultSpec(0.0, "restart", "router"), 2.0, "live 1")
    inj.run_aborted("router gone")
    inj.apply(FaultSpec(0.0, "kill", "uav4"), 3.0, "schedule")  # no such process
    assert [(r.target, r.outcome) for r in inj.records] == [
        ("radio", "recovered"),
        ("router", "aborted"),
        ("uav4", "lost"),
    ]
    assert targets.restarted == ["radio", "router"]
    assert inj.records[1].as_json()["source"] == "live 1"


# ----------------------------------------------------------------------------- the supervisor


@dataclass
class _Dead(Child):
    code: int | None = None

    def poll(self) -> int | None:
        return self.code


def test_restarts_back_off_and_are_bounded() -> None:
    events: list[tuple[str, str]] = []
    spawned: list[str] = []

    def respawn(name: str) -> Child:
        spawned.append(name)
        return _Dead(name, [], code=-9)  # dies again at once

    sup = ServiceSupervisor(
        SupervisionParams(max_restarts=2, backoff_s=1.0),
        respawn,
        lambda k, d: events.append((k, d)),
    )
    services: dict[str, Child] = {"radio": _Dead("radio", [], code=-9)}
    assert sup.poll(services, 0.0) == []
    assert sup.down("radio")
    assert sup.poll(services, 0.9) == []
    assert sup.poll(services, 1.0) == ["radio"]  # restart 1 after 1 s
    sup.poll(services, 1.0)  # noticed dead again: restart 2 after 2 s
    assert sup.poll(services, 2.9) == []
    assert sup.poll(services, 3.0) == ["radio"]
    sup.poll(services, 3.0)
    assert sup.given_up == {"radio"} and spawned == ["radio", "radio"]
    assert "not restarted" in events[-1][1]


def test_an_exit_0_is_a_finished_job_not_a_death() -> None:
    spawned: list[str] = []
    sup = ServiceSupervisor(
        SupervisionParams(), lambda n: spawned.append(n) or _Dead(n, []), lambda *_: None
    )
    services: dict[str, Child] = {"radio": _Dead("radio", [], code=0)}
    assert sup.poll(services, 0.0) == [] and sup.poll(services, 10.0) == []
    assert spawned == [] and sup.ended == {"radio"} and sup.given_up == set()


def test_a_requested_restart_is_immediate_and_uncounted() -> None:
    sup = ServiceSupervisor(
        SupervisionParams(max_restarts=0), lambda n: _Dead(n, []), lambda *_: None
    )
    services: dict[str, Child] = {"record": _Dead("record", [], code=0)}
    sup.request_restart("record")
    assert sup.poll(services, 5.0) == ["record"]  # no backoff
    assert sup.restarts == {} and sup.given_up == set()


# ----------------------------------------------------------------------------- the verdict


def test_coverage_and_gaps_excuse_only_a_lost_uavs_tail() -> None:
    seen = np.ones((10, 3), dtype=bool)
    assert coverage(seen) == 1.0 and data_gaps(seen, []) == 0
    seen[6:, 1] = False  # UAV column 1 died at loop 6
    assert data_gaps(seen, [1]) == 0
    assert data_gaps(seen, []) == 4  # not lost: its missing loops are lost data
    seen[2, 1] = False  # a hole before it died
    assert data_gaps(seen, [1]) == 1
    seen[3:5, 0] = False  # a router outage
    assert data_gaps(seen, [1]) == 3
    assert coverage(seen) == pytest.approx(23 / 30)


def test_the_exit_code_tells_the_truth() -> None:
    fine = {"collisions": 0, "obstacle_penetrations": 0}
    crash = {"collisions": 1, "obstacle_penetrations": 0}
    none = infrastructure_failures(aborted=None, gaps=0, dead_services=[])
    assert exit_code(interrupted=False, metrics=fine, failures=none) == EXIT_OK
    router = infrastructure_failures(aborted="router died", gaps=0, dead_services=["router"])
    assert router == ["aborted: router died", "router died and stayed dead"]
    assert exit_code(interrupted=False, metrics=fine, failures=router) == EXIT_INFRASTRUCTURE
    gaps = infrastructure_failures(aborted=None, gaps=5, dead_services=[])
    assert exit_code(interrupted=False, metrics=fine, failures=gaps) == EXIT_INFRASTRUCTURE
    assert exit_code(interrupted=False, metrics=None, failures=[]) == EXIT_INFRASTRUCTURE
    assert exit_code(interrupted=False, metrics=crash, failures=router) == EXIT_SAFETY
    assert exit_code(interrupted=True, metrics=fine, failures=router) == EXIT_INTERRUPTED


def test_swarm_fault_refuses_bad_input_with_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["fault", "--connect", "tcp/127.0.0.1:1", "--run", "r"]
    assert main([*args, "kill", "moon"]) == 2
    assert "target: must be uav<K>" in capsys.readouterr().err
    assert main([*args, "stop", "uav1"]) == 2
    assert "duration_s: stop needs" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main([*args, "explode", "radio"])
    assert exc.value.code == 2
    assert sys.executable  # the CLI ran in this process


def test_a_frozen_uavs_loops_are_excused_only_in_its_window() -> None:
    seen = np.ones((100, 2), dtype=bool)
    seen[30:52, 1] = False  # stopped at 3.0 s for 2 s, back by 5.2 s
    excused = fault_windows(seen.shape, 0.1, [(1, 3.0, 2.0)])
    assert data_gaps(seen, [], excused) == 0
    seen[70, 1] = False  # a later hole is lost data again
    assert data_gaps(seen, [], excused) == 1
    assert data_gaps(seen, [], fault_windows(seen.shape, 0.1, [(0, 3.0, 2.0)])) == 23


# ----------------------------------------------------------------------------- lost link


def test_a_uav_turns_deaf_after_the_timeout_and_resumes() -> None:
    watch = LinkWatch(LostLinkParams(timeout_s=1.5, action="hover"))
    assert watch.update(0.0, (0.0, 0.0, 5.0)) is None  # nothing heard yet: not expecting
    watch.heard(1.0)
    assert watch.update(2.5, (1.0, 0.0, 5.0)) is None  # exactly the timeout: not yet
    assert watch.update(2.6, (2.0, 0.0, 5.0)) == "deaf"
    assert watch.deaf and watch.hold == (2.0, 0.0, 5.0)
    assert watch.update(2.7, (2.1, 0.0, 5.0)) is None and watch.hold == (2.0, 0.0, 5.0)
    watch.heard(4.0)
    assert watch.update(4.0, (2.0, 0.0, 5.0)) == "resumed"
    # Caught up from the last batch before the silence.
    assert not watch.deaf and watch.hold is None and watch.outage_from == pytest.approx(1.0)
    go_on = LinkWatch(LostLinkParams(action="continue"))
    go_on.heard(0.0)
    assert go_on.update(2.0, (0.0, 0.0, 5.0)) == "deaf" and go_on.hold is None


def test_a_gap_shorter_than_the_deaf_timeout_is_still_an_outage_to_catch_up() -> None:
    # A router back within the deaf timeout swallows truths without a deaf spell.
    watch = LinkWatch(LostLinkParams(timeout_s=1.5, action="hover"))
    for t in (0.0, 0.25, 0.5):  # heartbeats: no outage
        watch.heard(t)
    assert watch.take_outage() is None
    watch.heard(1.5)  # 1.0 s of silence: less than the timeout, more than three heartbeats
    assert watch.update(1.5, (0.0, 0.0, 5.0)) is None and not watch.deaf
    assert watch.take_outage() == pytest.approx(0.5)
    assert watch.take_outage() is None  # caught up once


def test_batches_that_come_late_but_were_sent_in_time_are_no_outage() -> None:
    # An overloaded host: the radio sent a heartbeat every 0.25 s, they came in a burst.
    watch = LinkWatch(LostLinkParams(timeout_s=1.5, action="hover"))
    watch.heard(0.0, stamp=0.0)
    for i, stamp in enumerate((0.25, 0.5, 0.75, 1.0)):
        watch.heard(1.2 + 0.001 * i, stamp=stamp)
    assert watch.take_outage() is None
    watch.heard(3.0, stamp=2.9)  # the radio's sending stopped too: a real outage
    assert watch.take_outage() == pytest.approx(1.203)
    # The same after a deaf spell: late batches, no catch-up; a sending gap, a catch-up.
    watch.heard(3.1, stamp=3.0)
    assert watch.update(5.0, (0.0, 0.0, 5.0)) == "deaf"
    watch.heard(5.2, stamp=3.25)
    assert watch.update(5.2, (0.0, 0.0, 5.0)) == "resumed" and watch.take_outage() is None
    assert watch.update(7.0, (0.0, 0.0, 5.0)) == "deaf"
    watch.heard(7.5, stamp=7.4)
    assert watch.update(7.5, (0.0, 0.0, 5.0)) == "resumed"
    assert watch.take_outage() == pytest.approx(5.2)


def test_the_truth_buffer_keeps_the_last_loops() -> None:
    buf = TruthBuffer(keep=3)
    for k in range(6):
        buf.add(k, bytes([k]))
    assert buf.since(0) == [b"\x03", b"\x04", b"\x05"]
    assert buf.since(5) == [b"\x05"]


def test_lost_link_is_read_and_checked() -> None:
    s = load_scenario(WORLD, overrides=["lost_link.action=continue", "lost_link.timeout_s=3"])
    assert s.lost_link == LostLinkParams(3.0, "continue")
    assert load_scenario(WORLD).lost_link == LostLinkParams(1.5, "hover")
    with pytest.raises(ConfigError, match="lost_link.action: must be one of hover, continue"):
        load_scenario(WORLD, overrides=["lost_link.action=land"])
    with pytest.raises(ConfigError, match=r"lost_link.timeout_s: must be in \[0.5, 600\]"):
        load_scenario(WORLD, overrides=["lost_link.timeout_s=0"])
