"""The radio emulator for real: delays, losses, partitions and live control through Zenoh.

Measurement design of the end-to-end test (docs/radio.md, "Measuring the relay"): the radio
writes every channel decision (sender, receiver, seq, stamp, scheduled delivery time or drop
reason) and every UAV process writes every odometry it got: when its batch reached the Zenoh
handler and when it was delivered to the node (released from the hold at its time), on the
run's shared simulated clock (wall time since the common epoch). Joining the two on (sender,
receiver, seq):

- *delay excess* = delivered - scheduled delivery time: what the relay, two Zenoh hops and the
  receiving process add to the delay the channel model asked for;
- *lead* = scheduled - received: how far ahead of its time the entry reached the UAV;
- every frame the relay decided to deliver arrived, and nothing else did: Zenoh lost nothing;
- the share of frames the channel dropped for ``loss`` is inside the binomial interval.

Marked ``timing``: scripts/test.sh runs it alone, after the parallel part of the suite, because
the other test worker competing for the 2 cores would be measured with it (docs/radio.md).
"""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, SwarmCli, SwarmRunner, run_credentials, run_swarm
from scipy import stats

from swarmnet.config import load_scenario
from swarmnet.core.metrics import components
from swarmnet.evaluation import reach_graphs
from swarmnet.runtime.credentials import find_identity
from swarmnet.runtime.probe import join_logs
from swarmnet.transport import keys
from swarmnet.transport.messages import RadioStats
from swarmnet.transport.rejects import RejectCounter
from swarmnet.transport.zenoh import ZenohBus, free_tcp_port, loopback_endpoint

pytestmark = pytest.mark.multiprocess

UAVS = 20
DURATION_S = 20.0
BASE_S, JITTER_S, LOSS_P = 0.05, 0.02, 0.1


@pytest.mark.slow
@pytest.mark.timing
def test_end_to_end_delay_excess_loss_and_nothing_lost_with_20_uav_processes(
    swarm_cli: SwarmCli, tmp_path: Path
) -> None:
    endpoint = loopback_endpoint(free_tcp_port())
    run = "e2e"
    scen = [
        "nav_3d_5", "--uavs", str(UAVS), "--duration", repr(DURATION_S),
        "--set", f"radio.delay.base_s={BASE_S}", "--set", 'radio.delay.jitter="uniform"',
        "--set", f"radio.delay.jitter_s={JITTER_S}", "--set", f"radio.loss.iid_p={LOSS_P}",
    ]  # fmt: skip
    creds = run_credentials(tmp_path / "credentials", run, range(UAVS))
    secure = ["--credentials", str(creds.directory)]
    link = ["--connect", endpoint, "--run", run, *secure]
    swarm_cli("router", "--listen", endpoint, *secure, name="router")
    radio = swarm_cli(
        "radio", *scen, *link, "--decision-log", str(tmp_path / "decisions.csv"), name="radio"
    )
    uavs = [
        swarm_cli(
            "uav",
            *scen,
            "--id",
            str(k),
            *link,
            "--probe-log",
            str(tmp_path / f"probe{k}.csv"),
            name=f"uav{k}",
        )  # fmt: skip
        for k in range(UAVS)
    ]
    for k, uav in enumerate(uavs):
        assert uav.wait(timeout=150) == 0, f"uav{k}: {uav.stderr()}"
    assert radio.wait(timeout=30) == 0, radio.stderr()

    # Frames stamped in the last second may be due after their receiver finished: left out.
    horizon = DURATION_S - 1.0
    probes = {k: tmp_path / f"probe{k}.csv" for k in range(UAVS)}
    join = join_logs(tmp_path / "decisions.csv", probes, horizon)
    assert set(join.dropped) <= {"loss"}, f"unexpected drops {join.dropped} (all are in range)"
    sent, lost = join.decided, join.dropped.get("loss", 0)
    assert sent > 50_000
    assert not join.twice, f"{join.twice[:5]} arrived twice (no duplication configured)"
    # Zenoh lost nothing, and nothing arrived that the relay did not decide to deliver.
    missing = join.missing
    assert not missing, f"{len(missing)} delivered frames never arrived, e.g. {sorted(missing)[:5]}"
    assert not join.unexpected
    excess_ms, lead_ms = join.excess_ms(), join.lead_ms()
    median, p99 = np.median(excess_ms), np.percentile(excess_ms, 99)
    print(
        f"delay excess over {excess_ms.size} frames: median {median:.3f} ms, p99 {p99:.3f} ms, "
        f"max {excess_ms.max():.3f} ms; reached the UAV ahead of its time by median "
        f"{np.median(lead_ms):.1f} ms, 1st percentile {np.percentile(lead_ms, 1):.1f} ms"
    )
    assert excess_ms.min() >= -0.01, "a frame was delivered before its scheduled time"
    # The bounds, end to end through Zenoh.
    assert median <= 1.0
    assert p99 <= 5.0
    # The configured loss, within the binomial interval.
    test = stats.binomtest(lost, sent, LOSS_P)
    lo, hi = stats.binom.interval(0.99, sent, LOSS_P)
    print(f"loss {lost}/{sent} = {lost / sent:.4f}, 99 % interval [{lo:g}, {hi:g}]")
    assert lo <= lost <= hi
    assert test.pvalue > 0.01


@pytest.mark.slow
def test_two_swarms_through_swarm_run_never_hear_each_other(swarm_out: SwarmRunner) -> None:
    launcher = swarm_out(
        "run", "two_swarms", "--clock", "realtime", "--headless", "--duration", "20"
    ).finish(150)  # fmt: skip
    metrics = launcher.metrics()
    assert metrics["components"] == 2
    assert metrics["collisions"] == 0
    radio = metrics["radio"]
    assert radio["dropped_range"] > 0 and radio["delivered"] > 0
    data = launcher.recording()
    scenario = load_scenario(ROOT / "worlds" / "two_swarms.toml", duration_s=20.0)
    group_of = {u: gi for gi, g in enumerate(scenario.groups) for u in g}
    heard_within = 0
    for loop in data.neighbours:
        for uav, neighbours in loop.items():
            for other in neighbours:
                assert group_of[other] == group_of[uav], f"UAV {uav} heard UAV {other}"
                heard_within += 1
    assert heard_within > 0, "within a group the UAVs do hear each other"
    assert len(data.neighbours) >= 190


@pytest.mark.slow
def test_split_merge_lockstep_run_equals_sim_and_logs_the_radio_events(
    swarm_out: SwarmRunner,
) -> None:
    flight = ("split_merge", "--fidelity", "multirotor", "--duration", "30")
    launcher = swarm_out("run", *flight, "--clock", "lockstep", "--headless", name="run")
    code = launcher.wait(timeout=200)
    sim = swarm_out("sim", *flight, "--quiet", name="sim").finish(120)
    assert code == 0, launcher.stderr()
    run, expected = launcher.metrics(), sim.metrics()
    assert run["trajectory_sha256"] == expected["trajectory_sha256"]
    assert run["radio"] == expected["radio"]
    assert run["radio"]["dropped_partition"] > 0
    assert run["components"] == expected["components"] == 1
    data = launcher.recording()
    details = [e["detail"] for e in data.events if e["kind"] == "radio"]
    assert any("partition [0,1,2] [3,4,5]" in d for d in details), details
    assert any("heal" in d for d in details), details
    # The per-loop reach graph of the run, from the schedule: two components, then one.
    scenario = load_scenario(ROOT / "worlds" / "split_merge.toml", duration_s=30.0)
    reach = reach_graphs(scenario, data.positions)
    per_loop = [components(g) for g in reach]
    assert set(per_loop[:200]) == {2} and set(per_loop[250:]) == {1}


def _ctl(endpoint: str, run: str, *args: str) -> subprocess.CompletedProcess[str]:
    return run_swarm(
        "radio", "ctl", "--connect", endpoint, "--run", run, "--timeout", "10", *args, timeout=60
    )


class _Stats:
    """The newest ``RadioStats`` of a run, from a subscription on the test's own session."""

    def __init__(self) -> None:
        self.latest: RadioStats | None = None
        self.changed = threading.Event()
        self.rejects = RejectCounter()
        self.stamps: list[tuple[float, bool]] = []
        """Every message's ``(stamp, has link rows)``, in arrival order."""

    def __call__(self, key: str, payload: bytes) -> None:
        msg = self.rejects.decode(key, payload, RadioStats)
        if msg is not None:
            self.stamps.append((msg.stamp, bool(msg.links)))
        if msg is not None and (self.latest is None or msg.seq > self.latest.seq):
            self.latest = msg
            self.changed.set()

    def wait_newer(self, than: RadioStats | None, timeout_s: float = 10.0) -> RadioStats:
        return self.wait_for(lambda s: than is None or s.seq > than.seq, timeout_s)

    def wait_for(self, enough: Callable[[RadioStats], bool], timeout_s: float) -> RadioStats:
        """The newest stats once ``enough`` holds for them (the counters only grow, so the
        first such stats after a run of newer ones); fails after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            latest = self.latest
            if latest is not None and enough(latest):
                return latest
            self.changed.wait(0.2)
            self.changed.clear()
        raise AssertionError(f"radio stats: not there in {timeout_s} s (newest: {self.latest})")


# The run outlasts the test's steps, and the test ends it with Ctrl-C's SIGINT once its checks
# are done. Every step is bounded (90 s for the first stats, 60 s for a few seconds of flight,
# 120 s for 1500 deliveries at p = 0.5, 60 s a `swarm radio ctl`), and so is the whole test
# (pytest's 300 s timeout), so the run outlasts them all. With a 30 s run, on a loaded machine
# the 1500 deliveries took longer than the run: it ended, its credentials went with it, and
# the third `swarm radio ctl` could not connect.
CTL_RUN_S = 600


@pytest.mark.slow
def test_radio_ctl_changes_loss_live_in_a_realtime_run(swarm_out: SwarmRunner) -> None:
    run = "ctl-live"
    launcher = swarm_out(
        "run", "nav_planar_5", "--clock", "realtime", "--headless", "--duration", str(CTL_RUN_S),
        "--run-id", run,
    )  # fmt: skip
    endpoint = launcher.process.router_endpoint(30.0)
    stats = _Stats()
    # The test watches as the run's monitor, with the credentials `swarm run` wrote (and
    # `swarm radio ctl` below finds the controller's there by itself).
    monitor = find_identity(run, "monitor", None).client_config()
    with ZenohBus(connect=[endpoint], open_timeout_s=10.0, extra=monitor) as bus:
        bus.subscribe(keys.radio_stats(run), stats)
        stats.wait_newer(None, timeout_s=90.0)
        # A few seconds of flight.
        before = stats.wait_for(lambda s: dict(s.counters)["sent"] >= 400, timeout_s=60.0)
        assert dict(before.counters)["dropped_loss"] == 0
        answer = _ctl(endpoint, run, "set", "loss.iid_p=0.5")
        assert answer.returncode == 0, answer.stderr
        assert "applied set loss.iid_p=0.5" in answer.stdout
        applied = stats.wait_newer(before)
        sent = dict(applied.counters)["sent"]
        after = stats.wait_for(lambda s: dict(s.counters)["sent"] - sent >= 1500, timeout_s=120.0)
        a, b = dict(applied.counters), dict(after.counters)
        share = (b["dropped_loss"] - a["dropped_loss"]) / (b["sent"] - a["sent"])
        assert 0.4 < share < 0.6, share
        # Per-link counters say the same, link by link (a full message: the counters-only
        # ones between carry no rows).
        full = stats.wait_for(lambda s: s.seq >= after.seq and bool(s.links), timeout_s=10.0)
        links = {(s, r): c for s, r, c in full.links}
        assert len(links) == 20
        assert all(c[0] == c[1] + sum(c[2:]) for c in links.values())
        assert all(c[3] > 0 for c in links.values()), "every link lost some (index 3 = loss)"
        # Bad input: exit 2 with one clear line; nothing changes.
        bad = _ctl(endpoint, run, "set", "loss.iid_p=1.5")
        assert bad.returncode == 2 and "loss.iid_p: must be in [0, 1]" in bad.stderr
        assert len(bad.stderr.strip().splitlines()) == 1
        healed = _ctl(endpoint, run, "set", "loss.iid_p=0")
        assert healed.returncode == 0, healed.stderr
    # The counters come every counts_period_s (0.25 s; a killed radio loses at most that of
    # them), the link rows with them every stats_period_s (1 s). Medians: a loaded host
    # delays single ticks.
    gaps = np.diff([t for t, _ in stats.stamps])
    full_gaps = np.diff([t for t, rows in stats.stamps if rows])
    assert len(gaps) > 20 and 0.2 <= float(np.median(gaps)) <= 0.3, gaps
    assert 0.9 <= float(np.median(full_gaps)) <= 1.2, full_gaps
    launcher.process.signal(signal.SIGINT)  # the checks are done: end the run (exit 130)
    launcher.finish(60, code=130)
    metrics = launcher.metrics()
    assert metrics["interrupted"] is True
    assert metrics["radio"]["dropped_loss"] >= b["dropped_loss"] > 0
    events = [e["detail"] for e in launcher.recording().events if e["kind"] == "radio"]
    assert any("applied set loss.iid_p=0.5" in d for d in events), events
