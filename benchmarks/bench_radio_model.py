"""Microseconds per ``RadioChannel.transmit`` call for each channel model.

Plain script: ``.venv/bin/python benchmarks/bench_radio_model.py [--seconds-per-model S]``.
Traffic is a 20-UAV swarm broadcasting at 10 Hz (380 calls per tick, 3,800 per simulated
second) on a slowly moving 60 m x 60 m layout, so every stage of the pipeline is exercised.
Prints a markdown table (best of 5 repeats, to damp noise from the other core's load).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.params import (
    BurstParams,
    DelayParams,
    LossParams,
    PathLossParams,
    QueueParams,
    RadioParams,
)

UAVS = 20
RATE_HZ = 10.0
CALLS_PER_TICK = UAVS * (UAVS - 1)

CASES: dict[str, RadioParams] = {
    "disk (default, ideal)": RadioParams(),
    "quadratic": RadioParams(model="quadratic", range_m=60.0),
    "ramp": RadioParams(model="ramp", range_m=60.0, loss=LossParams(ramp_start_m=20.0)),
    "logdistance + shadowing": RadioParams(
        model="logdistance", range_m=math.inf, pathloss=PathLossParams(shadowing_db=4.0)
    ),
    "logdistance, table PER": RadioParams(
        model="logdistance",
        range_m=math.inf,
        pathloss=PathLossParams(
            per_curve="table", table_snr_db=(0.0, 5.0, 10.0, 20.0), table_per=(1, 0.6, 0.1, 0)
        ),
    ),
    "disk + iid 0.2": RadioParams(loss=LossParams(iid_p=0.2)),
    "disk + Gilbert-Elliott": RadioParams(burst=BurstParams(bad_fraction=0.1)),
    "disk + uniform jitter + FIFO": RadioParams(
        delay=DelayParams(base_s=0.05, jitter="uniform", jitter_s=0.02, fifo=True)
    ),
    "disk + truncated-normal jitter": RadioParams(
        delay=DelayParams(base_s=0.05, jitter="normal", jitter_s=0.02)
    ),
    "disk + bitrate cap 250 kbit/s": RadioParams(queue=QueueParams(bitrate_bps=250e3)),
    "everything (logdistance)": RadioParams(
        model="logdistance",
        range_m=200.0,
        duplicate_p=0.01,
        loss=LossParams(iid_p=0.05),
        burst=BurstParams(bad_fraction=0.1),
        delay=DelayParams(
            base_s=0.05, propagation_mps=299_792_458.0, jitter="normal", jitter_s=0.01, fifo=True
        ),
        queue=QueueParams(bitrate_bps=250e3),
    ),
}


def layout(tick: int) -> list[tuple[float, float, float]]:
    """Positions of the swarm at ``tick``: a jittering 5 x 4 grid, 15 m apart."""
    return [
        (15.0 * (i % 5) + math.sin(0.05 * tick + i), 15.0 * (i // 5), 10.0 + math.cos(i))
        for i in range(UAVS)
    ]


def _no_op(t: float, i: int, j: int, p_i: object, p_j: object) -> None:
    return None


def one_run(params: RadioParams | None, ticks: int) -> tuple[float, RadioChannel]:
    """Seconds spent in ``transmit`` for ``ticks`` ticks (positions precomputed outside).

    ``params=None`` times the same loop around a no-op function: the harness's own cost.
    """
    channel = RadioChannel(params or RadioParams(), seed=1)
    frames = [layout(k) for k in range(ticks)]
    transmit: Callable[..., object] = channel.transmit if params else _no_op
    start = time.perf_counter()
    for k, pos in enumerate(frames):
        t = k / RATE_HZ
        for i in range(UAVS):
            p_i = pos[i]
            for j in range(UAVS):
                if i != j:
                    transmit(t, i, j, p_i, pos[j])
    return time.perf_counter() - start, channel


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=300, help="ticks per repeat (default 300)")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    calls = args.ticks * CALLS_PER_TICK
    print(f"{UAVS} UAVs at {RATE_HZ:g} Hz: {CALLS_PER_TICK * RATE_HZ:,.0f} calls per second;")
    print(f"{calls:,} calls per repeat, best of {args.repeats}.\n")
    overhead = min(one_run(None, args.ticks)[0] for _ in range(args.repeats)) / calls * 1e6
    print("| model | µs / call | share of one core at 3,800 calls/s | delivered |")
    print("|---|---:|---:|---:|")
    print(f"| (harness loop around a no-op, included below) | {overhead:.2f} | | |")
    for name, params in CASES.items():
        best, channel = min(
            (one_run(params, args.ticks) for _ in range(args.repeats)), key=lambda r: r[0]
        )
        us = best / calls * 1e6
        delivered = channel.counters["delivered"] / channel.counters["sent"]
        share = us * 1e-6 * CALLS_PER_TICK * RATE_HZ
        print(f"| {name} | {us:.2f} | {share:.2%} | {delivered:.1%} |")


if __name__ == "__main__":
    main()
