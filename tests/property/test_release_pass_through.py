"""``ReleaseQueue.pass_through`` is ``push`` then ``pop_due`` whenever it takes a batch.

The realtime UAV hands every batch to ``pass_through`` first (issue 13: at capacity every
entry is due on arrival) and falls back to ``push`` when it declines; so for any hold state and
any batch, what it returns must be what the two calls would have released, in the same order,
with the same ``late`` count, and the hold left as it was. Checked against a twin queue; and
``pass_through_rows`` (the same on columns) against ``pass_through``.
"""

from __future__ import annotations

import copy

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.core.types import Odometry
from swarmnet.radio.release import ReleaseQueue

_times = st.sampled_from([0.0, 0.05, 0.1, 0.1, 0.15, 0.2, 0.3])
_entry = st.tuples(st.integers(0, 5), _times)  # (sender, due)
_batch = st.tuples(st.lists(_entry, max_size=12), st.booleans(), _times, _times)


def _odometry(sender: int, seq: int) -> Odometry:
    return Odometry(sender, seq, 0.0, (float(sender), 0.0, 1.0), (0.0, 0.0, 0.0))


@settings(max_examples=300, deadline=None)
@given(st.lists(_batch, min_size=1, max_size=6), st.integers(1, 4), st.booleans())
def test_pass_through_is_push_then_pop(
    batches: list[tuple[list[tuple[int, float]], bool, float, float]],
    per_sender: int,
    known_only: bool,
) -> None:
    senders = frozenset(range(5)) if known_only else None
    fast = ReleaseQueue(max_ahead_s=0.25, per_sender=per_sender, senders=senders)
    taken = 0
    for b, (entries, timed, received, wait) in enumerate(batches):
        odometry = [_odometry(s, 10 * b + i) for i, (s, _t) in enumerate(entries)]
        due = [t for _s, t in entries] if timed else []
        now = received + wait
        slow = copy.deepcopy(fast)
        slow.push(odometry, due, b, received)
        expected = [(r.odometry, r.due) for r in slow.pop_due(now)]
        before = copy.deepcopy(fast)
        columns = copy.deepcopy(fast)  # the realtime UAV's variant on columns must agree
        by_rows = columns.pass_through_rows(
            np.array([o.uav_id for o in odometry], np.int64), np.array(due), received, now
        )
        got = fast.pass_through(odometry, due, received, now)
        assert (by_rows is None) == (got is None) and columns.late == fast.late
        if by_rows is not None and got is not None:
            order, due_sorted = by_rows
            ordered = odometry if order is None else [odometry[i] for i in order.tolist()]
            assert list(zip(ordered, due_sorted.tolist(), strict=True)) == got
        if got is None:
            assert (fast._heap, fast.late, fast.rejected) == (
                before._heap, before.late, before.rejected
            )  # fmt: skip
            fast.push(odometry, due, b, received)
            fast.pop_due(now)
        else:
            taken += 1
            assert got == expected
            assert fast.late == slow.late and fast.rejected == slow.rejected
            assert len(fast) == len(slow) and fast.next_due() == slow.next_due()
        assert len(fast) == len(slow)
