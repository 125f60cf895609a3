"""``swarm replay``: recording -> snapshots, the player, key parsing, the recorded console."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from cli.main import main
from cli.replay_cmd import frame, parse_keys, play
from swarmnet.config import load_scenario
from swarmnet.record import RunRecorder, read_run
from swarmnet.replay import SPEEDS, Player, Recording
from swarmnet.sim import simulate

REPO = Path(__file__).resolve().parents[2]
WIDTH, HEIGHT = 100, 30


@pytest.fixture(scope="module")
def forest(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """forest9_3d for 30 s, recorded, with UAV 4's radio off from 10 s to 15 s."""
    out = tmp_path_factory.mktemp("forest")
    world = out / "forest9_3d.toml"
    world.write_text(
        (REPO / "worlds" / "forest9_3d.toml").read_text()
        + '\n[[radio_schedule]]\nt_s = 10.0\naction = "blackout"\nuav = 4\n'
        + '\n[[radio_schedule]]\nt_s = 15.0\naction = "heal"\n'
    )
    scenario = load_scenario(world, duration_s=30.0)
    with RunRecorder(out / "run.mcap", scenario.meta()) as rec:
        simulate(scenario, recorder=rec)
    return out


def text_of(recording: Recording, player: Player) -> str:
    console = Console(record=True, width=WIDTH, file=io.StringIO())
    console.print(frame(recording, player))
    return console.export_text()


def test_snapshot_is_the_recorded_loop(forest: Path) -> None:
    recording = Recording.load(forest)
    run = read_run(forest / "run.mcap")
    assert recording.loops == 300 and recording.end_s == pytest.approx(30.0)
    k = recording.index_at(12.34)
    assert run.t[k] <= 12.34 < run.t[k + 1]
    snap = recording.snapshot(k)
    assert snap.sim_time_s == pytest.approx(run.t[k]) and snap.scenario == "forest9_3d"
    assert [r.uav_id for r in snap.uavs] == list(run.uav_ids)
    for col, row in enumerate(snap.uavs):
        assert row.health == "alive"
        assert row.position == pytest.approx(tuple(run.positions[k, col]))
        assert row.speed_mps == pytest.approx(float(np.linalg.norm(run.velocities[k, col])))
        assert row.neighbours == len(run.neighbours[k][row.uav_id])
        others = np.delete(run.positions[k], col, axis=0)
        nearest = np.min(np.linalg.norm(others - run.positions[k, col], axis=1))
        assert row.nearest_neighbour_m == pytest.approx(nearest)
    assert len(snap.obstacles) == 45 and snap.goal == (80.0, 0.0, 5.0)
    # Only the events up to the loop's time.
    assert snap.events and all(e.t <= run.t[k] + 1e-9 for e in snap.events)
    assert len(snap.events) < len(run.events)
    assert dict(snap.radio)["heard"] == 28  # 9 UAVs that all hear each other but UAV 4
    # The radio's counters as recorded at 12.0 s (once a second): 120 loops of 9 x 8 links.
    radio = dict(snap.radio)
    assert radio["sent"] == 120 * 9 * 8 and radio["dropped_blackout"] > 0
    assert snap.radio_age_s == pytest.approx(run.t[k] - 12.0)
    assert recording.snapshot(0).radio[0][0] == "heard"  # before the first counters
    assert any(e.kind == "radio" and e.detail == "blackout UAV 4" for e in snap.events)
    # UAV 4's 8 links go once its neighbours' entries for it expire (1 s after the blackout).
    lost = {k: dict(recording.snapshot(k).radio)["lost"] for k in range(recording.loops)}
    (when,) = [float(recording.run.t[k]) for k, n in lost.items() if n]
    assert 10.0 < when <= 11.5 and sum(lost.values()) == 8


def test_player_plays_pauses_seeks_and_changes_speed() -> None:
    p = Player(start_s=0.1, end_s=30.0, dt_s=0.1, t=0.1, speed=2.0)
    p = p.advance(1.5)
    assert p.t == pytest.approx(3.1)
    paused = p.press(" ")
    assert paused is not None and paused.paused and paused.advance(10.0).t == pytest.approx(3.1)
    after = paused.press("right")
    assert after is not None and after.t == pytest.approx(8.1) and after.paused
    back = after.press("left")
    assert back is not None and back.t == pytest.approx(3.1)
    step = p.press(".")
    assert step is not None and step.t == pytest.approx(3.2) and step.paused
    assert step.press(",") is not None and step.press(",").t == pytest.approx(3.1)  # type: ignore[union-attr]
    faster = p.press("+")
    assert faster is not None and faster.speed == 4.0
    slower = p.press("-")
    assert slower is not None and slower.speed == 1.0
    # Clamped to the recording, and the speed to SPEEDS.
    assert p.advance(1000.0).t == 30.0 and p.advance(1000.0).at_end
    assert p.press("home").t == 0.1  # type: ignore[union-attr]
    top = Player(0.0, 1.0, 0.1, 0.0, speed=SPEEDS[-1]).press("+")
    assert top is not None and top.speed == SPEEDS[-1]
    for key in ("q", "\x1b", "\x03"):
        assert p.press(key) is None


def test_parse_keys() -> None:
    assert parse_keys(" \x1b[C\x1b[Dq") == [" ", "right", "left", "q"]
    assert parse_keys("\x1bOC+-") == ["right", "+", "-"]
    assert parse_keys("\x1b[5~.") == ["."]  # PageUp: not ours, dropped
    assert parse_keys("\x1b") == ["\x1b"]


def test_recorded_console_frame(forest: Path) -> None:
    recording = Recording.load(forest)
    player = Player.of(recording, speed=4.0).press("right")
    assert player is not None
    text = text_of(recording, player)
    lines = text.splitlines()
    assert len(lines) <= HEIGHT and max(map(len, lines)) <= WIDTH
    assert "forest9_3d (3d)" in lines[0] and "t 5.1 s" in lines[0] and "9 alive" in lines[0]
    assert re.search(r"replay playing · 4x · t 5\.1 / 30\.0 s", lines[-1])
    assert re.search(r"heard\s+36", text)  # the ideal channel at 5 s: all hear all
    paused = player.press(" ")
    assert paused is not None and "replay paused" in text_of(recording, paused)
    assert text == text_of(recording, player)  # pure


def test_play_runs_to_the_end_without_a_terminal(forest: Path) -> None:
    recording = Recording.load(forest)
    out = io.StringIO()
    console = Console(file=out, force_terminal=True, width=WIDTH, height=HEIGHT)
    end = play(recording, Player.of(recording, speed=64.0), console=console, fd=None, fps=20)
    shown = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", out.getvalue())
    assert end.at_end and "t 30.0 s ·" in shown and "replay end · 64x" in shown


def test_bad_input_exits_2(tmp_path: Path) -> None:
    assert main(["replay", str(tmp_path / "nothing")]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(tmp_path), "--speed", "0"])
    assert exc.value.code == 2
