"""``--foxglove`` options: addresses, the optional extra, pacing, and the error paths (exit 2)."""

from __future__ import annotations

import socket
import sys
import time

import pytest

from cli.live_opts import Pacer
from cli.main import main
from swarmnet.errors import ConfigError
from swarmnet.live.foxglove import parse_address, reserve_address


def test_parse_address() -> None:
    assert parse_address("127.0.0.1:8765") == ("127.0.0.1", 8765)
    assert parse_address("9000") == ("127.0.0.1", 9000)
    assert parse_address(":0") == ("127.0.0.1", 0)
    assert parse_address("[::1]:8765") == ("::1", 8765)
    for bad in ("localhost:http", "1.2.3.4:70000", "nope"):
        with pytest.raises(ConfigError, match="--foxglove"):
            parse_address(bad)


def test_reserve_address_picks_a_port_and_refuses_a_taken_one() -> None:
    host, port = reserve_address("127.0.0.1:0")
    assert host == "127.0.0.1" and port > 0
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        with pytest.raises(ConfigError, match=f"--foxglove 127.0.0.1:{busy}: cannot listen"):
            reserve_address(f"127.0.0.1:{busy}")


def test_without_the_extra_the_option_is_a_clear_error_and_the_rest_works(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # import foxglove -> ImportError
    assert main(["sim", "nav_planar_5", "--duration", "1", "--quiet", "--foxglove"]) == 2
    assert main(["run", "nav_planar_5", "--duration", "1", "--headless", "--foxglove"]) == 2
    errors = capsys.readouterr().err
    assert errors.count("needs foxglove-sdk") == 2 and "swarmnet[foxglove]" in errors
    assert "Traceback" not in errors
    # Without --foxglove nothing needs it.
    assert main(["sim", "nav_planar_5", "--duration", "1", "--quiet"]) == 0


def test_bad_live_options_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sim", "nav_planar_5", "--duration", "1", "--quiet", "--speed", "2"]) == 2
    assert "--speed: paces the live view" in capsys.readouterr().err
    assert main(["sim", "nav_planar_5", "--quiet", "--foxglove", "1:2:x"]) == 2
    speed0 = ["sim", "nav_planar_5", "--quiet", "--foxglove", ":0", "--speed", "0"]
    assert main(speed0) == 2
    assert "--speed: must be > 0" in capsys.readouterr().err


def test_pacer_holds_loops_back_to_real_time_times_speed() -> None:
    pace = Pacer(0.05, speed=2.0)  # 25 ms a loop
    start = time.monotonic()
    for k in range(1, 9):
        pace.wait(k)
    elapsed = time.monotonic() - start
    # The first call anchors the clock at loop 1: seven steps of 25 ms follow.
    assert 7 * 0.025 - 0.01 < elapsed < 7 * 0.025 + 0.15
