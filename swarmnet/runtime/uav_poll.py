"""Whether a realtime UAV polls its radio batches on the loop's thread (issue 13).

A realtime UAV takes in what the radio sent it at two points of each loop (before it
broadcasts and at its step phase, ``UavProcess._collect_until``), after a timed wait. With a
handler (``ZenohBus.subscribe``) each batch runs Python on zenoh-python's callback thread, which
takes the GIL from the loop and hands the result over: at 64 processes on 2 cores 0.35-0.41 ms
of CPU a loop per UAV. Polled (``subscribe_polled``), a batch waits inside Zenoh until the loop
wakes from its own wait and drains it there: no thread, no hand-off.

What polling gives up is the wake-up *on arrival*: an entry sent ahead (a configured delay,
docs/radio.md "sent ahead") must be delivered at its delivery time, which may fall inside the
loop's wait, so the loop must wake when the batch comes. A radio without a configured delay
never sends ahead: it puts one batch a loop, late on arrival, shortly before the receiver
steps (``swarmnet.radio.coalesce``), and the loop would not wake for it anyway
(``RadioInbox.on_batch``). So a UAV polls only when its scenario's radio has no delay, and
turns back to a handler for good if a batch ever has to be held (a delay set live with
``swarm radio ctl``: ``UavProcess._take_polled``).
"""

from __future__ import annotations

import math

from swarmnet.radio.params import RadioParams
from swarmnet.scenario import Scenario

_DELAY_KEYS = ("delay.", "queue.")
"""``[radio]`` keys a scheduled ``set`` may change that can delay a delivery."""


def no_delay(radio: RadioParams) -> bool:
    """Whether ``radio`` delivers every entry at its frame time (no delay, no jitter, no
    propagation term, no bitrate queue): nothing is ever sent ahead."""
    delay, queue = radio.delay, radio.queue
    return (
        delay.base_s == 0.0
        and delay.jitter_s == 0.0
        and math.isinf(delay.propagation_mps)
        and math.isinf(queue.bitrate_bps)
    )


def polls_radio(scenario: Scenario, *, lockstep: bool) -> bool:
    """Whether a UAV of ``scenario`` polls its radio batches: realtime, a radio without delay
    and no scheduled change that could add one (module docstring). Lockstep waits for each
    tick's batch and keeps its handler."""
    if lockstep or not no_delay(scenario.radio):
        return False
    return not any(
        key.startswith(_DELAY_KEYS) for event in scenario.schedule for key, _v in event.changes
    )
