"""``ColumnAgent`` (a columnar neighbour table, issue 13) against ``SwarmAgent`` (a dict).

``SwarmAgent`` hears one ``Odometry`` at a time, with ``ReachGuard``'s lists; ``ColumnAgent``
hears a batch at a time, with ``ColumnGuard``'s columns. For any sequence of batches
(senders repeated within a batch, older and equal ``seq``, stamps from the future or past the
timeout, seq jumps, lateness around one loop, own entries) and prunes, the column agent
(vectorized or entry by entry) must hold
the same table, receive times, lateness, refusal counts, events and reach-guard records, and
hand Algorithm 1 the same neighbours (offsets carried forward, stalled flags) bit for bit.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmnet.config import load_scenario
from swarmnet.core.agent import FUTURE_TOLERANCE_S, SwarmAgent
from swarmnet.core.column_agent import ColumnAgent
from swarmnet.core.neighbour_table import VECTOR_FROM
from swarmnet.core.odometry_rows import OdometryRows
from swarmnet.core.reach_guard import GuardParams, ReachGuard
from swarmnet.core.reach_guard_columns import ColumnGuard
from swarmnet.core.types import Odometry

SCENARIO = load_scenario("worlds/nav_3d_5.toml")
PARAMS = SCENARIO.swarm
OWN = 3
ROSTER = {u: (float(u), 0.0, 5.0) for u in range(12)}
GOAL = (20.0, 0.5, 5.0)


def _dict_agent() -> SwarmAgent:
    agent = SwarmAgent(OWN, PARAMS, None, GOAL, SCENARIO.altitude)
    agent.guard = ReachGuard(OWN, ROSTER, GuardParams(5.0, 1.0))
    return agent


def _column_agent() -> ColumnAgent:
    agent = ColumnAgent(OWN, PARAMS, None, GOAL, SCENARIO.altitude)
    agent.guard = ColumnGuard.like(ReachGuard(OWN, ROSTER, GuardParams(5.0, 1.0)))
    return agent


fields = st.tuples(
    st.integers(0, 40),  # seq
    st.floats(-2.0, 0.6),  # stamp offset from now
    st.floats(-50.0, 50.0),  # x
    st.sampled_from([0.0, 0.05, 0.1, 0.1000001, 0.35, 1.2]),  # lateness
)


@st.composite
def batch(draw: st.DrawFn) -> list[tuple[int, int, float, float, float]]:
    """Mostly distinct senders (3 is the receiver itself), sometimes one of them again."""
    ids = draw(st.lists(st.integers(0, 11), unique=True, max_size=12))
    ids += draw(st.lists(st.sampled_from(ids), max_size=2)) if ids else []
    return [(u, *draw(fields)) for u in ids]


batches = st.lists(st.tuples(batch(), st.booleans(), st.floats(0.0, 1.5)), min_size=1, max_size=8)


@settings(max_examples=150, deadline=None)
@given(batches)
def test_columns_hear_as_the_dict_table(script: list[tuple[list, bool, float]]) -> None:
    agent, oracle = _column_agent(), _dict_agent()
    now = 10.0
    for entries, prune, advance in script:
        now += advance
        odoms = [
            Odometry(u, s, now + dt_s, (x, 1.0, 5.0), (0.5, 0.0, 0.0))
            for u, s, dt_s, x, _ in entries
        ]
        late = [lt for *_, lt in entries]
        for o, lt in zip(odoms, late, strict=True):
            oracle.hear(o, now, lt)
        if odoms:
            agent.hear_rows(OdometryRows.of(odoms), now, np.array(late))
        if prune:
            oracle.prune(now)
            agent.prune(now)
        _compare(agent, oracle, now, advance)


def test_a_large_batch_of_distinct_senders_takes_the_vectorized_path() -> None:
    """The equality above covers both paths only if both run: a batch of VECTOR_FROM or more
    distinct senders is heard vectorized (and as the dict table would)."""
    agent, oracle = _column_agent(), _dict_agent()
    odoms = [Odometry(u, 5, 9.9, (float(u), 2.0, 5.0), (0.0, 1.0, 0.0)) for u in range(12)]
    odoms[5] = Odometry(5, 5, 10.0 + FUTURE_TOLERANCE_S + 0.01, (0.0, 0.0, 5.0), (0.0,) * 3)
    assert len({o.uav_id for o in odoms}) >= VECTOR_FROM
    for o in odoms:
        oracle.hear(o, 10.0, 0.0)
    agent.hear_rows(OdometryRows.of(odoms), 10.0, np.zeros(len(odoms)))
    assert dict(agent.table) == oracle.table and agent.rejected["future"] == 1
    own = Odometry(OWN, 1, 10.0, (3.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    offsets = {nb.uav_id: nb.offset for nb in agent.neighbours(own)}
    age = 10.0 - 9.9  # carried forward as the scalar agent does it
    assert offsets[0] == (0.0 + 0.0 * age - 3.0, 2.0 + 1.0 * age - 0.0, 5.0 + 0.0 * age - 5.0)
    assert 5 not in offsets and OWN not in offsets and len(offsets) == 10


def _compare(agent: ColumnAgent, oracle: SwarmAgent, now: float, advance: float = 0.0) -> None:
    """Both agents hold the same table (in ascending ids), records and guard, and give the
    same neighbours (with their stalled flags) to a UAV ``advance`` m along x."""
    assert agent.guard is not None and oracle.guard is not None
    assert dict(agent.table) == oracle.table
    assert list(agent.table) == sorted(oracle.table)
    assert agent.received == oracle.received
    assert agent.late == oracle.late
    assert agent.rejected == oracle.rejected
    assert agent.events == oracle.events
    assert agent.guard.stamps == oracle.guard.stamps
    assert agent.guard.positions == oracle.guard.positions
    assert agent.guard.newest == oracle.guard.newest
    own = Odometry(OWN, 0, now - 0.05, (3.0 + advance, 1.0, 5.0), (1.0, 0.0, 0.0))
    assert agent.neighbours(own, now) == oracle.neighbours(own, now)


# What may go wrong with one entry of a loop's full batch: nothing (most loops), an older or
# equal seq, a stamp from the future or past the timeout, a seq jump, an older stamp.
_MISHAPS = st.sampled_from(["none", "none", "none", "old_seq", "future", "stale", "jump", "back"])


@settings(max_examples=100, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(0, 11), _MISHAPS, st.sampled_from([0.0, 0.1, 0.1000001, 0.35])),
        min_size=2,
        max_size=12,
    )
)
def test_a_full_batch_each_loop_as_the_dict_table(script: list[tuple[int, str, float]]) -> None:
    """A realtime UAV's usual loop: every neighbour once, in id order, each newer (the column
    table's and guard's whole-column pass), sometimes with one entry that must be refused or
    kept out (the general pass then)."""
    agent, oracle = _column_agent(), _dict_agent()
    others = [u for u in range(12) if u != OWN]
    for k, (who, mishap, late_s) in enumerate(script):
        now = 10.0 + 0.1 * k
        odoms = []
        for u in others:
            seq, stamp = k + 1, now - 0.02
            if u == who:
                if mishap == "old_seq":
                    seq = k
                elif mishap == "future":
                    stamp = now + FUTURE_TOLERANCE_S + 0.01
                elif mishap == "stale":
                    stamp = now - PARAMS.neighbour_timeout_s - 0.01
                elif mishap == "jump":
                    seq = k + 10
                elif mishap == "back":
                    stamp = now - 0.5
            odoms.append(Odometry(u, seq, stamp, (float(u) + 0.01 * k, 1.0, 5.0), (0.5, 0.0, 0.0)))
        late = [late_s if u == who else 0.0 for u in others]
        for o, lt in zip(odoms, late, strict=True):
            oracle.hear(o, now, lt)
        agent.hear_rows(OdometryRows.of(odoms), now, np.array(late))
        _compare(agent, oracle, now)
