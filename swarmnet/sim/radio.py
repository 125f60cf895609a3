"""The radio relay of ``swarm sim`` without frames or bytes: decisions and deliveries as arrays.

``RadioRelay`` (swarmnet.radio.relay) queues each loop's N frames, sorts them by (stamp,
sender, seq), applies the schedule's events due by the first frame's stamp, decides every
(frame, receiver) pair in rounds of one frame per sender (``swarmnet.radio.batch.decide``),
pushes the deliveries on per-receiver heaps ordered by (time, order number) and hands over
what is due by the tick. In ``swarm sim`` every UAV broadcasts exactly once a loop, all frames
stamped with the loop's time, so the frames of a tick are one round and the schedule is cut
once, before it. This class makes the same calls on the same ``RadioChannel``, with the same
order numbers, and keeps the pending deliveries as arrays instead of heaps: the same
decisions, the same counters, the same deliveries in the same order.

What the relay does besides and ``swarm sim`` never needs: frames that fail validation (the
sender's encode raises first, ``SwarmNetBatch.broadcast`` checks the same bounds), floods
beyond ``MAX_FRAMES_PER_TICK`` (one frame a sender a tick), per-link counters (nothing in a
simulation's outputs reads them), live control.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmnet.radio.batch import DELIVERED, decide
from swarmnet.radio.channel import RadioChannel
from swarmnet.radio.near_pairs import NearPairs
from swarmnet.radio.schedule import RadioEvent, ScheduleCursor, apply_event
from swarmnet.sim import radio_kernel, sparse_decide

_DUE_SLACK_S = 1e-9
"""As the relay's: float rounding of ``k * dt`` must not push a delivery to the next tick."""


@dataclass
class Delivered:
    """One tick's hand-over, per receiver in ascending id, each in (time, order) order."""

    receiver: np.ndarray
    """Receiver index (``uav_ids`` order)."""
    sender: np.ndarray
    """Sender index (``uav_ids`` order)."""
    stamp: np.ndarray
    seq: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    goal_distance: np.ndarray
    """``math.dist`` of the odometry's position to the goal (0 without a goal)."""


_FIELDS = (
    "at", "order", "receiver", "sender", "stamp", "seq", "position", "velocity", "goal_distance"
)  # fmt: skip


class BatchRadio:
    """The relay and its channel for N UAVs that each broadcast once every loop."""

    def __init__(
        self,
        channel: RadioChannel,
        uav_ids: tuple[int, ...],
        schedule: tuple[RadioEvent, ...],
        on_event: Callable[[float, RadioEvent, str | None], None],
        *,
        compiled: bool = False,
    ) -> None:
        self.channel = channel
        self._kernels = radio_kernel.kernels() if compiled else None
        """The compiled round (``radio_kernel``), for the channels it applies to."""
        self._links_for: np.ndarray | None = None
        self._links: tuple[Any, ...] = ()
        """The kernel's link arguments (indices, size, flat states), kept while the link
        arrays are the same (they are replaced when they grow)."""
        self._params_for: object = None
        self._channel_args: tuple[Any, ...] = ()
        self.n = len(uav_ids)
        self._by_id = np.argsort(np.asarray(uav_ids, np.int64), kind="stable")
        """Sorted position -> index in ``uav_ids``: the relay's frame and receiver order."""
        self._rank = np.empty(self.n, np.int64)
        self._rank[self._by_id] = np.arange(self.n)
        self._sorted_ids = [uav_ids[i] for i in self._by_id.tolist()]
        self._near = NearPairs()
        self._every: tuple[np.ndarray, np.ndarray] | None = None
        """The candidate links of the sparse decisions, kept while the swarm moves little."""
        self._cursor = ScheduleCursor(schedule)
        self._on_event = on_event
        self._order = 0
        self._pending: dict[str, np.ndarray] = {
            "at": np.zeros(0),
            "order": np.zeros(0, np.int64),
            "receiver": np.zeros(0, np.int64),
            "sender": np.zeros(0, np.int64),
            "stamp": np.zeros(0),
            "seq": np.zeros(0, np.int64),
            "position": np.zeros((0, 3)),
            "velocity": np.zeros((0, 3)),
            "goal_distance": np.zeros(0),
        }

    @property
    def rank(self) -> np.ndarray:
        """(N,) each UAV's place in ascending id order."""
        return self._rank

    def _all_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(sender, receiver) of every pair i != j, receiver-major (made once)."""
        if self._every is None:
            n = self.n
            rj, fi = np.divmod(np.arange(n * n, dtype=np.int64), n)
            other = fi != rj
            self._every = (fi[other], rj[other])
        return self._every

    def _decide_compiled(
        self, t: float, pos: np.ndarray, candidates: tuple[np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``sparse_decide.decide_delivered`` of this tick's round (every UAV's broadcast,
        stamped ``t``, for every other UAV) by the compiled ``radio_kernel.decide_round``: the
        same delivered pairs, link states and counters."""
        assert self._kernels is not None
        ch, n = self.channel, self.n
        fi, rj = candidates
        m = len(fi)  # fresh outputs: the deliveries may be held (views of them, no copies)
        out_f, out_r, out_at, out_again = (np.empty(m, np.int64), np.empty(m, np.int64),
                                           np.empty(m), np.empty(m))  # fmt: skip
        tallies = np.zeros(3, np.int64)
        links = ch.links
        if self._links_for is not links.count:  # first tick, or the arrays grew
            li = links.indices(self._sorted_ids)  # may grow the arrays
            flat = (links.count.reshape(-1), links.bad.reshape(-1), links.last_at.reshape(-1),
                    links.key.reshape(-1))  # fmt: skip
            self._links = (li, links.count.shape[0], *flat)
            self._links_for = links.count
        if self._params_for is not ch.params:  # the parameters in force (``update`` replaces)
            self._channel_args = radio_kernel.channel_arguments(ch)
            self._params_for = ch.params
        delivered = self._kernels["decide_round"](
            fi, rj, np.ascontiguousarray(pos), float(ch._range), *self._links, float(t),
            float(t), *self._channel_args, out_f, out_r, out_at, out_again, tallies,
        )  # fmt: skip
        burst, loss, duplicated = tallies.tolist()
        sent = n * n - n
        counters = ch.counters  # as add_counters adds them
        counters["sent"] += sent
        counters["delivered"] += delivered
        counters["duplicated"] += duplicated
        for reason, count in (("range", sent - delivered - burst - loss), ("loss", loss),
                              ("burst", burst)):  # fmt: skip
            if count:
                counters["dropped_" + reason] += count
        return out_f[:delivered], out_r[:delivered], out_at[:delivered], out_again[:delivered]

    def _delivered_now(
        self,
        t: float,
        seq: int,
        fis: np.ndarray,
        rjs: np.ndarray,
        odom_position: np.ndarray,
        odom_velocity: np.ndarray,
        goal_distance: np.ndarray,
    ) -> Delivered:
        """The hand-over of delivered pairs (sorted places ``fis``, ``rjs``) all due now."""
        m = len(fis)
        stamp, seqs = np.full(m, t), np.full(m, seq, np.int64)
        if self._kernels is None:
            senders = self._by_id.take(fis)
            return Delivered(
                self._by_id.take(rjs), senders, stamp, seqs, odom_position.take(senders, axis=0),
                odom_velocity.take(senders, axis=0), goal_distance.take(senders),
            )  # fmt: skip
        got = Delivered(np.empty(m, np.int64), np.empty(m, np.int64), stamp, seqs,
                        np.empty((m, 3)), np.empty((m, 3)), np.empty(m))  # fmt: skip
        self._kernels["gather_deliveries"](
            fis, rjs, self._by_id, np.ascontiguousarray(odom_position),
            np.ascontiguousarray(odom_velocity), np.ascontiguousarray(goal_distance),
            got.receiver, got.sender, got.position, got.velocity, got.goal_distance,
        )  # fmt: skip
        return got

    def _apply(self, t: float, event: RadioEvent) -> None:
        try:
            apply_event(self.channel, event)
        except ValueError as err:
            self._on_event(t, event, str(err))
            return
        self._on_event(t, event, None)

    def tick(
        self,
        t: float,
        seq: int,
        odom_position: np.ndarray,
        odom_velocity: np.ndarray,
        true_position: np.ndarray,
        goal_distance: np.ndarray,
    ) -> Delivered:
        """Decide this loop's broadcasts (every UAV's, stamped ``t``) and hand over what is due
        by ``t``."""
        if self._cursor.pending:
            for event in self._cursor.due(t):
                self._apply(max(t, event.t_s), event)
        n = self.n
        by_id = self._by_id
        pos = true_position[by_id]
        ids, stamps = self._sorted_ids, np.full(n, t)
        if sparse_decide.applies_to_all_pairs(self.channel):
            # The candidates come receiver-major, frames in order (``NearPairs`` for a large
            # swarm, every pair for a small one, the pairs ``decide`` would look at), and so
            # do the delivered pairs: no sort, and no (F, R) arrays.
            if sparse_decide.applies(self.channel, n * n):
                candidates = self._near.pairs(pos, self.channel._range)
            else:
                candidates = self._all_pairs()
            if self._kernels is not None and radio_kernel.applies(self.channel):
                fis, rjs, at, again = self._decide_compiled(t, pos, candidates)
            else:
                fis, rjs, at, again = sparse_decide.decide_delivered(
                    self.channel, stamps, ids, pos, ids, pos, candidates
                )
        else:
            result = decide(self.channel, stamps, ids, [seq] * n, pos, ids, pos)
            # Receiver-major, so deliveries come out grouped by receiver, in frame order.
            rjs, fis = np.nonzero(np.ascontiguousarray(result.code.T) == DELIVERED)
            at = result.first[fis, rjs]
            again = result.second[fis, rjs]
        dup = again == again  # a duplicate (NaN otherwise)
        duplicated = bool(dup.any())
        p = self._pending
        # Nothing held, no copies, all due now at one time (a channel without delay): in
        # (receiver, time, order) order already.
        held = len(p["at"]) > 0
        if not held and not duplicated and (not len(at) or (at == at[0]).all() and at[0] <= t):
            self._order += 2 * n * max(1, n)
            return self._delivered_now(t, seq, fis, rjs, odom_position, odom_velocity,
                                       goal_distance)  # fmt: skip
        order = self._order + 2 * (fis * n + rjs)
        if duplicated:
            fis = np.concatenate([fis, fis[dup]])
            rjs = np.concatenate([rjs, rjs[dup]])
            order = np.concatenate([order, order[dup] + 1])
            at = np.concatenate([at, again[dup]])
        self._order += 2 * n * max(1, n)
        senders = by_id.take(fis)
        new = {
            "at": at,
            "order": order,
            "receiver": by_id.take(rjs),
            "sender": senders,
            "stamp": np.full(len(fis), t),
            "seq": np.full(len(fis), seq, np.int64),
            "position": odom_position.take(senders, axis=0),
            "velocity": odom_velocity.take(senders, axis=0),
            "goal_distance": goal_distance.take(senders),
        }
        if held:
            new = {k: np.concatenate([p[k], new[k]]) for k in _FIELDS}
        due = new["at"] <= t + _DUE_SLACK_S
        if due.all():
            now, self._pending = new, {k: v[:0] for k, v in new.items()}
        else:
            now = {k: v[due] for k, v in new.items()}
            self._pending = {k: v[~due] for k, v in new.items()}
        sort = np.lexsort((now["order"], now["at"], self._rank[now["receiver"]]))
        return Delivered(*(now[k][sort] for k in _FIELDS[2:]))
