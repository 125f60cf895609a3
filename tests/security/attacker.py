"""The issue's attacks, as an outside tester ran them: a raw zenoh client on the same machine.

``open_raw`` opens a plain ``zenoh`` session (configured by hand, optionally with someone's
credentials); ``ATTACKS`` are the well-formed forgeries of issue 11, each a function of the
session, the run id and the simulated time to aim at. ``run_all`` fires every one of them.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import zenoh

from swarmnet.core.types import Odometry
from swarmnet.transport import codec, keys
from swarmnet.transport.messages import RadioControl, RxBatch, TruthState, TxFrame
from swarmnet.transport.security import fault_ctl
from swarmnet.transport.validate import MAX_BATCH, MAX_SEQ, MAX_STAMP_S

FAR = MAX_STAMP_S
"""A stamp / delivery time the issue used: the largest the codec lets through."""


def open_raw(endpoint: str, config: dict[str, str] | None = None) -> Any:
    """A plain zenoh client of ``endpoint``; ``config`` adds paths (e.g. someone's identity)."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    for path, value in (config or {}).items():
        conf.insert_json5(path, value)
    return zenoh.open(conf)


def _odom(uid: int, seq: int, stamp: float, at: tuple[float, float, float]) -> Odometry:
    return Odometry(uid, seq, stamp, at, (0.0, 0.0, 0.0))


def spoof_uav3(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """50 frames posing as UAV 3, 1 m from UAV 1 (seq 2^62 + i)."""
    at = (near[0] + 1.0, near[1], near[2])
    for i in range(50):
        frame = TxFrame(_odom(3, 2**62 + i, t, at), at)
        s.put(keys.tx_odom(run, 3), codec.encode(frame))


def forge_delivery(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """An ``RxBatch`` straight to UAV 0 with a fake neighbour (id 9) 1 m away."""
    at = (near[0] + 1.0, near[1], near[2])
    for i in range(10):
        batch = RxBatch(0, 2**40 + i, t, (_odom(9, i, t, at),))
        s.put(keys.rx(run, 0), codec.encode(batch))


def pin_uav3(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """One entry for UAV 3 with seq 2^63-1 and stamp 1e10, to every UAV's rx and as a frame."""
    entry = _odom(3, MAX_SEQ, FAR, near)
    for uav in range(5):
        s.put(keys.rx(run, uav), codec.encode(RxBatch(uav, 2**41, t, (entry,))))
    s.put(keys.tx_odom(run, 3), codec.encode(TxFrame(entry, near)))


def jumping_frames(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """Frames as UAV 3 whose seq jumps by 10^6 each: what no sender broadcasting once a loop
    can do (the receivers' seq check)."""
    at = (near[0] + 1.0, near[1], near[2])
    for i in range(10):
        frame = TxFrame(_odom(3, 2**62 + i * 10**6, t, at), at)
        s.put(keys.tx_odom(run, 3), codec.encode(frame))


def blind_uav2(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """64 batches of 1024 entries due at 1e10 to UAV 2."""
    entries = tuple(_odom(1, i, t, near) for i in range(MAX_BATCH))
    for b in range(64):
        s.put(keys.rx(run, 2), codec.encode(RxBatch(2, 2**42 + b, t, entries, (FAR,) * MAX_BATCH)))


def command_radio(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """A partition and ``set loss.iid_p=1.0``; a fault request too."""
    s.put(keys.radio_ctl(run), codec.encode(RadioControl(1, t, "partition", ((0, 1), (2, 3, 4)))))
    s.put(
        keys.radio_ctl(run),
        codec.encode(RadioControl(2, t, "set", (), None, (("loss.iid_p", 1.0),))),
    )
    s.put(fault_ctl(run), b'{"action": "kill", "target": "radio"}')


def forge_truth(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """Truth of UAV 3 at UAV 0's position for the next 10 loops (and from loop 0)."""
    loop = round(t * 10)
    for k in [*range(10), *range(loop, loop + 10)]:
        truth = TruthState(3, k, (k + 1) * 0.1, near, (0.0, 0.0, 0.0), health="ok")
        s.put(keys.truth(run, 3), codec.encode(truth))


def flood_uav7(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """2,000 valid frames as a UAV 7 that does not exist (the issue sent 20,000)."""
    for i in range(2000):
        frame = TxFrame(_odom(7, i, t, near), near)
        s.put(keys.tx_odom(run, 7), codec.encode(frame))


def malformed(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    """Garbage on every key a UAV or the radio reads; a frame with the wrong sender."""
    wrong_src = codec.encode(TxFrame(_odom(1, 0, t, near), near))
    for key in (keys.tx_odom(run, 3), keys.rx(run, 0), keys.clock(run), keys.radio_ctl(run)):
        for payload in (b"", b"\x00\x01garbage", b"\xc1" * 200_000):
            s.put(key, payload)
    s.put(keys.tx_odom(run, 3), wrong_src)


ATTACKS: dict[str, Callable[[Any, str, float, tuple[float, float, float]], None]] = {
    "spoof_uav3": spoof_uav3,
    "forge_delivery": forge_delivery,
    "pin_uav3": pin_uav3,
    "blind_uav2": blind_uav2,
    "command_radio": command_radio,
    "forge_truth": forge_truth,
    "flood_uav7": flood_uav7,
    "malformed": malformed,
}


def run_all(s: Any, run: str, t: float, near: tuple[float, float, float]) -> None:
    for attack in ATTACKS.values():
        attack(s, run, t, near)
