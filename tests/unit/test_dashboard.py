"""The pure dashboard render: hand-made and recorded-like snapshots via Console(record=True)."""

from __future__ import annotations

import dataclasses
import io
import math
import re
import threading
import time

import pytest
from rich.console import Console, RenderableType

from swarmnet.config import load_scenario
from swarmnet.core.types import Box, Cylinder
from swarmnet.dashboard import snapshot as shown
from swarmnet.dashboard.live import run_dashboard
from swarmnet.dashboard.map import MAP_HEIGHT, MAP_WIDTH, draw_map
from swarmnet.dashboard.monitor import SwarmMonitor
from swarmnet.dashboard.snapshot import Event, Snapshot, UavRow
from swarmnet.dashboard.view import render
from swarmnet.sim import simulate
from swarmnet.transport import codec, keys
from swarmnet.transport.memory import MemoryBus
from swarmnet.transport.messages import TruthState

WIDTH, HEIGHT = 100, 30
BRAILLE = re.compile("[\u2801-\u28ff]")
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def text_of(renderable: RenderableType, *, width: int = WIDTH, styles: bool = False) -> str:
    console = Console(
        record=True,
        width=width,
        file=io.StringIO(),
        force_terminal=styles,
        color_system="standard" if styles else None,
    )
    console.print(renderable)
    return console.export_text(styles=styles)


def map_lines(text: str) -> list[str]:
    """The inside of the map panel (left column of the bottom half)."""
    lines = text.splitlines()
    top = next(i for i, line in enumerate(lines) if line.startswith("╭─ top view"))
    return [line[2 : MAP_WIDTH - 2] for line in lines[top + 1 : top + MAP_HEIGHT - 1]]


def table_line(text: str, uav: int) -> str:
    (line,) = [ln for ln in text.splitlines() if re.match(rf"\s*{uav}\s+-?\d", ln)]
    return line


def row(uav: int, health: str = shown.ALIVE, **kw: object) -> UavRow:
    base: dict[str, object] = {
        "position": (10.0 * uav, 1.0 * uav, 5.0),
        "speed_mps": 1.5,
        "neighbours": 3,
        "nearest_neighbour_m": 2.8,
        "nearest_obstacle_m": 6.2,
        "neighbour_age_s": 0.1,
        "message_age_s": 0.2,
        "status": "ok",
        "stamp": 12.3,
    }
    base.update(kw)
    return UavRow(uav, health, **base)  # type: ignore[arg-type]


@pytest.fixture
def hand_made() -> Snapshot:
    return Snapshot(
        run="demo",
        elapsed_s=42.0,
        scenario="handmade",
        mode="planar",
        sim_time_s=12.3,
        uavs=(
            row(0),
            row(1, shown.STALE, message_age_s=2.5, status="overrun"),
            row(2, shown.LOST, message_age_s=9.0),
            UavRow(3, shown.WAITING),
            row(4, nearest_neighbour_m=0.3, neighbours=0),
        ),
        obstacles=(Cylinder(15.0, 8.0, 2.0), Box((25.0, -8.0, 5.0), (2.0, 8.0, 10.0))),
        goal=(60.0, 0.0, 5.0),
        goal_tolerance_m=5.0,
        uav_radius_m=0.25,
        radio=(("sent", 4321), ("delivered", 3210), ("dropped_range", 17), ("dropped_loss", 0)),
        radio_age_s=0.4,
        rejected=(("malformed", 2),),
        events=(
            Event(1.0, shown.JOINED, 0, "first truth message"),
            Event(3.5, shown.LEFT, 2, "liveliness token gone"),
            Event(4.0, shown.REJECTED, 3, "swarm/demo/uav3/truth: malformed: garbage", count=2),
        ),
    )


def test_table_shows_every_uav_and_marks_lost_and_stale(hand_made: Snapshot) -> None:
    text = text_of(render(hand_made))
    for uav in (0, 1, 2, 4):
        assert table_line(text, uav)  # exactly one table row per UAV with a position
    assert "lost" in table_line(text, 2) and "9.0" in table_line(text, 2)
    assert "stale overrun" in table_line(text, 1)
    assert re.search(r"^\s*3\s+–\s+–\s+–.*waiting", text, re.M)  # not heard yet: no numbers
    assert "12.3 s" in text.splitlines()[0] and "2 alive 1 stale 1 lost 1 waiting" in text


def test_colours_mean_health(hand_made: Snapshot) -> None:
    styled = text_of(render(hand_made), styles=True)
    red, yellow = "\x1b[1;31m", "\x1b[1;33m"
    lost_line = next(ln for ln in styled.splitlines() if "lost" in ANSI.sub("", ln) and "9.0" in ln)
    assert red + "lost" in lost_line and re.match(re.escape(red) + r"\s*2\b", lost_line)
    stale_line = next(ln for ln in styled.splitlines() if "overrun" in ln)
    assert yellow + "stale" in stale_line
    # A nearest-neighbour distance under two UAV radii is a collision: red.
    close_line = next(ln for ln in styled.splitlines() if "0.30" in ln)
    assert re.search(re.escape(red) + r"\s*0\.30", close_line)


def test_map_shows_obstacles_uavs_and_goal(hand_made: Snapshot) -> None:
    lines = map_lines(text_of(render(hand_made)))
    body = "\n".join(lines)
    assert len(lines) == MAP_HEIGHT - 2
    assert BRAILLE.search(body), "obstacles and the goal zone are drawn in braille"
    glyphs = [(r, c, ch) for r, line in enumerate(lines) for c, ch in enumerate(line)]
    where = {ch: (r, c) for r, c, ch in glyphs if ch in "0124G"}
    assert set(where) == {"0", "1", "2", "4", "G"}  # 3 has no position: not on the map
    assert "3" not in body
    # x grows to the right: uav 0 (x=0) is left of uav 4 (x=40), which is left of the goal.
    assert where["0"][1] < where["4"][1] < where["G"][1]


def test_map_axes_and_scale() -> None:
    up = Snapshot(
        run="r",
        elapsed_s=0.0,
        uavs=(row(0, position=(0.0, 20.0, 1.0)), row(1, position=(0.0, -20.0, 1.0))),
        obstacles=(Cylinder(0.0, 0.0, 3.0),),
    )
    lines = draw_map(up, 40, 10).plain.splitlines()
    assert len(lines) == 10 and all(len(line) == 40 for line in lines)
    (r0,) = [r for r, line in enumerate(lines) if "0" in line]
    (r1,) = [r for r, line in enumerate(lines) if "1" in line]
    assert r0 < r1  # y grows upwards
    (rt,) = {r for r, line in enumerate(lines) if BRAILLE.search(line)} & {(r0 + r1) // 2}
    assert r0 < rt < r1  # the obstacle at y=0 lies between them


def test_render_is_pure(hand_made: Snapshot) -> None:
    first = text_of(render(hand_made))
    assert text_of(render(hand_made)) == first
    assert text_of(render(hand_made), styles=True) == text_of(render(hand_made), styles=True)


def test_fits_a_100x30_terminal(hand_made: Snapshot) -> None:
    text = text_of(render(hand_made))
    lines = text.splitlines()
    assert len(lines) <= HEIGHT
    assert max(len(line) for line in lines) <= WIDTH


def test_radio_counters_and_events_shown(hand_made: Snapshot) -> None:
    text = text_of(render(hand_made))
    assert re.search(r"sent\s+4321", text) and re.search(r"deliv\s+3210", text)
    assert re.search(r"range\s+17", text)
    assert "dashboard rejected 2 (malformed 2)" in text
    assert "0.4 s ago" in text
    assert re.search(r"uav2 lost liveliness token gone", text)
    assert re.search(r"uav3 rejected ×2", text)


def test_empty_snapshot() -> None:
    text = text_of(render(Snapshot(run="r", elapsed_s=0.0, uavs=())))
    for hint in ("no UAV heard yet", "no radio stats yet", "no events yet"):
        assert hint in text
    assert "0 UAVs: 0 alive" in text


def test_many_uavs_are_summarised_but_unhealthy_ones_always_shown() -> None:
    rows = tuple(row(i, shown.LOST if i in (25, 28) else shown.ALIVE) for i in range(30))
    text = text_of(render(Snapshot(run="r", elapsed_s=0.0, uavs=rows), max_rows=10))
    assert len(text.splitlines()) <= HEIGHT
    assert "… 21 more (21 alive)" in text
    assert "lost" in table_line(text, 25) and "lost" in table_line(text, 28)


@pytest.fixture(scope="module")
def recorded() -> Snapshot:
    """A snapshot as a live forest9_3d swarm gives it: 30 s of ``swarm sim`` sent as truth."""
    scenario = load_scenario("worlds/forest9_3d.toml", duration_s=30.0)
    result = simulate(scenario)
    bus, now = MemoryBus(), [100.0]
    # Mid-flight: the monitor's scenario lasts longer than the 30 s flown (else all are done).
    flying = load_scenario("worlds/forest9_3d.toml", duration_s=60.0)
    monitor = SwarmMonitor(bus, "rec", flying, clock=lambda: now[0])
    pos, vel = result.positions[-1], result.trajectory.velocities[-1]
    for k, uid in enumerate(scenario.uav_ids):
        p = tuple(float(v) for v in pos[k])
        others = [math.dist(p, pos[j]) for j in range(len(pos)) if j != k]
        obstacle = min(
            math.hypot(p[0] - o.x, p[1] - o.y) - o.radius
            for o in scenario.obstacles
            if isinstance(o, Cylinder)
        )
        msg = TruthState(
            uid,
            len(result.t),
            float(result.t[-1]),
            p,  # type: ignore[arg-type]
            tuple(float(v) for v in vel[k]),  # type: ignore[arg-type]
            neighbours=sum(d < scenario.radio.range_m for d in others),
            nearest_neighbour_m=min(others),
            nearest_obstacle_m=max(0.0, obstacle),
            neighbour_age_s=0.1,
            health="ok",
        )
        bus.put(keys.truth("rec", uid), codec.encode(msg))
    import msgpack

    bus.put(keys.radio_stats("rec"), msgpack.packb(result.metrics["radio"]))
    now[0] += 0.3
    return monitor.snapshot(now[0])


def test_recorded_snapshot(recorded: Snapshot) -> None:
    text = text_of(render(recorded))
    lines = text.splitlines()
    assert len(lines) <= HEIGHT and max(map(len, lines)) <= WIDTH
    assert "forest9_3d (3d)" in lines[0] and "9 alive" in lines[0]
    for uav in range(9):
        assert "alive" in table_line(text, uav)
    body = "".join(map_lines(text))
    # Every UAV is on the map under its own id, once; none had to be folded into "*".
    assert [body.count(str(u)) for u in range(9)] == [1] * 9
    assert "*" not in body
    assert len(BRAILLE.findall(body)) > 10  # the trees around them
    assert re.search(r"sent\s+\d+", text) and "G" in body
    assert text == text_of(render(recorded))


def test_run_dashboard_draws_live_and_stops() -> None:
    bus = MemoryBus()
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=WIDTH, height=HEIGHT)
    msg = TruthState(7, 1, 1.0, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), health="ok")
    calls = [0]

    def stop() -> bool:
        calls[0] += 1
        if calls[0] == 2:  # the monitor is subscribed by now: a UAV shows up
            bus.put(keys.truth("live", 7), codec.encode(msg))
        return calls[0] > 4

    run_dashboard(bus, "live", None, stop, refresh_hz=50.0, console=console)
    plain = ANSI.sub("", out.getvalue())
    assert "swarmnet · run live" in plain
    assert re.search(r"\b7\s+1\.0\s+2\.0\s+3\.0", plain)
    assert bus._subscriptions == []  # the monitor let go; the bus is still the caller's


def test_goal_line_shows_arrivals_and_a_stall(hand_made: Snapshot) -> None:
    replace = dataclasses.replace
    stalled = replace(hand_made, arrived=3, stall_s=25.0, longest_stall_s=31.0)
    lines = text_of(render(stalled)).splitlines()
    assert lines[1].startswith("goal 3/5 arrived · stall 25 s (longest 31 s)")
    assert len(lines) <= HEIGHT
    moving = replace(hand_made, arrived=1, stall_s=0.5, longest_stall_s=2.0)
    line = text_of(render(moving)).splitlines()[1]
    assert line.startswith("goal 1/5 arrived") and "stall" not in line
    there = replace(hand_made, arrived=5, all_arrived_at_s=45.1, stall_s=0.0, longest_stall_s=2.0)
    assert text_of(render(there)).splitlines()[1].startswith("goal 5/5 at 45.1 s")
    assert not text_of(render(hand_made)).splitlines()[1].startswith("goal")  # none watched


def test_the_last_frame_waits_for_the_last_truth_messages() -> None:
    """The launcher leaves the dashboard when its UAV processes have exited, but their last
    truth messages can still be on their way: the last frame must show them done."""
    from swarmnet.dashboard.live import DashboardLive

    scenario = load_scenario("worlds/nav_planar_5.toml", duration_s=1.0)
    last = scenario.loops - 1
    bus = MemoryBus()
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=WIDTH, height=HEIGHT)

    def truth_of(uid: int, seq: int) -> bytes:
        msg = TruthState(uid, seq, seq * 0.1, (1.0, 2.0, 3.0), (0.0, 0.0, 0.0), health="ok")
        return codec.encode(msg)

    def late_last_loop() -> None:
        time.sleep(0.3)
        for uid in scenario.uav_ids:
            bus.put(keys.truth("end", uid), truth_of(uid, last))

    with DashboardLive(bus, "end", scenario, refresh_hz=20.0, console=console) as live:
        for uid in scenario.uav_ids:
            bus.put(keys.truth("end", uid), truth_of(uid, last - 1))
        sender = threading.Thread(target=late_last_loop)
        sender.start()
        assert not live.monitor.settled()
    sender.join(timeout=5)
    plain = ANSI.sub("", out.getvalue())
    assert f"0 alive {len(scenario.uav_ids)} done" in plain.rsplit("swarmnet · run", 1)[-1]
