"""``ReleaseQueue.push_and_pop`` is ``push`` then ``pop_due``: same entries, order, counts."""

from __future__ import annotations

import random

from swarmnet.core.types import Odometry
from swarmnet.radio.release import ReleaseQueue


def _queue() -> ReleaseQueue:
    return ReleaseQueue(max_ahead_s=1.2, per_sender=6, senders=frozenset(range(8)))


def test_push_and_pop_matches_push_then_pop_due() -> None:
    rng = random.Random(7)
    for case in range(400):
        slow, fast = _queue(), _queue()
        now = 10.0
        for step in range(6):
            n = rng.randint(0, 9)
            odometry = [
                Odometry(rng.randint(0, 9), case * 100 + step * 10 + i, now - 0.05, (0.0,) * 3,
                         (0.0,) * 3)
                for i in range(n)
            ]  # fmt: skip
            kind = rng.random()
            if kind < 0.2:
                due: list[float] = []
            elif kind < 0.7:  # all due already (the fast path), in any order, some ties
                due = [now - rng.choice((0.0, 0.01, 0.02, 0.03)) for _ in range(n)]
            else:  # some due later, some far ahead
                due = [now + rng.choice((-0.01, 0.0, 0.04, 0.5, 3.0)) for _ in range(n)]
            received = now
            slow.push(odometry, due, step, received)
            expected = slow.pop_due(now)
            got = fast.push_and_pop(odometry, due, step, received, now)
            assert got == expected
            assert fast.rejected == slow.rejected and fast.late == slow.late
            assert len(fast) == len(slow) and fast.next_due() == slow.next_due()
            now += rng.choice((0.0, 0.03, 0.1))
