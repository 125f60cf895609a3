"""Radio channel models: pure and seeded (no I/O, no clocks, no Zenoh, no logging).

A ``RadioChannel`` decides, for one broadcast from ``sender`` heard by ``receiver``, whether it
is delivered and when. Callers pass simulated time explicitly, in time order, so the same seed
gives the same decisions in ``swarm sim`` (MemoryBus) and ``swarm run`` (Zenoh relay).

Pipeline of one ``transmit`` call (the first stage that drops decides the reason)::

    sender blacked out?                     -> "blackout"
    sender queue full (bitrate cap)?        -> "queue"      (per sender, once per broadcast)
    receiver blacked out?                   -> "blackout"
    sender and receiver in different groups -> "partition"
    distance > range_m?                     -> "range"
    Gilbert-Elliott link in a lossy state?  -> "burst"      (per link, two-state Markov chain)
    distance model / shadowing / i.i.d.     -> "loss"       (one draw for the combined loss)
    deliver at depart + base + d/c + jitter  (clamped >= t), maybe a duplicate, FIFO clamp

Determinism: no random stream is consumed. Every draw is a pure function of (seed, sender,
receiver, the link's packet number, the draw's purpose), a splitmix64 hash
(``swarmnet.radio.draws``), and the state a link carries (packet count, burst state, FIFO
time) lives in per-link arrays (``swarmnet.radio.links``). So a link's decisions depend only on
the seed and on the calls made *on that link*, and deciding a tick one call at a time, all at
once (``swarmnet.radio.batch.decide``) or in shards of receivers gives the same results. The
sender queue is the one piece of shared state, and it is deterministic and receiver-order
independent: all calls of one broadcast (same sender, ``t`` and ``seq``) share one queue
decision.

The parameters are ``swarmnet.radio.params.RadioParams`` (the scenario's ``[radio]`` table).
See ``docs/radio.md``.
"""

from __future__ import annotations

import bisect
import math
from collections import Counter, deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from swarmnet.radio import draws
from swarmnet.radio.links import LinkState
from swarmnet.radio.params import JITTERS, PathLossParams, RadioParams

Vec3 = tuple[float, float, float]

REASONS = ("range", "loss", "burst", "queue", "partition", "blackout")
COUNTER_KEYS = ("sent", "delivered", "duplicated", *(f"dropped_{r}" for r in REASONS))
SPEED_OF_LIGHT_MPS = 299_792_458.0

# --- pure channel formulas (used by the hot path and by tests/docs as reference) -------------


def path_loss_db(distance_m: float, p: PathLossParams) -> float:
    """Median log-distance path loss in dB (no shadowing); flat below ``ref_distance_m``."""
    ratio = max(distance_m, p.ref_distance_m) / p.ref_distance_m
    return p.ref_loss_db + 10.0 * p.exponent * math.log10(ratio)


def packet_error_rate(snr_db: float, p: PathLossParams) -> float:
    """Packet error rate at ``snr_db`` through the configured curve."""
    if p.per_curve == "table":
        xs, ys = p.table_snr_db, p.table_per
        if snr_db <= xs[0]:
            return ys[0]
        if snr_db >= xs[-1]:
            return ys[-1]
        i = bisect.bisect_right(xs, snr_db)
        w = (snr_db - xs[i - 1]) / (xs[i] - xs[i - 1])
        return ys[i - 1] + w * (ys[i] - ys[i - 1])
    z = (snr_db - p.snr50_db) / p.slope_db
    # Two branches so exp() never overflows for SNRs far from the midpoint.
    if z >= 0.0:
        e = math.exp(-z)
        return e / (1.0 + e)
    return 1.0 / (1.0 + math.exp(z))


def distance_loss(distance_m: float, params: RadioParams) -> float:
    """Loss probability of the distance model at median shadowing (0 dB), within range."""
    if params.model == "disk":
        return 0.0
    if params.model == "quadratic":
        return params.loss.edge_p * (distance_m / params.range_m) ** 2
    if params.model == "ramp":
        start = params.loss.ramp_start_m
        if distance_m <= start:
            return 0.0
        return params.loss.edge_p * min(1.0, (distance_m - start) / (params.range_m - start))
    pl = params.pathloss
    return packet_error_rate(pl.tx_power_dbm - path_loss_db(distance_m, pl) - pl.noise_dbm, pl)


# --- the channel -------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Delivery:
    """The channel's decision for one (broadcast, receiver) pair.

    ``deliver_at`` holds the simulated arrival times in ascending order (empty when dropped,
    two when the channel duplicates); ``reason`` names why it was dropped (one of ``REASONS``).
    """

    deliver_at: tuple[float, ...]
    reason: str | None = None


_DROPPED = {reason: Delivery((), reason) for reason in REASONS}


class _SenderQueue:
    """Transmission-finish times of a sender's queued broadcasts and its last decision."""

    __slots__ = ("finishes", "key", "depart")

    def __init__(self) -> None:
        self.finishes: deque[float] = deque()
        self.key: tuple[float, int | None] | None = None
        self.depart: float | None = None


class RadioChannel:
    """Seeded channel for a whole swarm: per-link decisions, runtime faults and counters.

    ``counters`` is a ``Counter`` over ``COUNTER_KEYS`` (all present from the start), with
    ``sent == delivered + sum(dropped_*)``; ``duplicated`` counts extra copies.
    """

    def __init__(self, params: RadioParams, seed: int) -> None:
        self.seed = seed
        self.counters: Counter[str] = Counter(dict.fromkeys(COUNTER_KEYS, 0))
        self.links = LinkState(seed)
        self._queues: dict[int, _SenderQueue] = {}
        self._blackout: set[int] = set()
        self._group: dict[int, int] = {}
        self._faults = False
        self._configure(params)

    @property
    def params(self) -> RadioParams:
        """The parameters in force (replace them with ``update``)."""
        return self._params

    def _configure(self, params: RadioParams) -> None:
        """Cache what the hot path needs as plain attributes (one lookup each per call)."""
        self._params = params
        self._range = params.range_m
        self._iid = params.loss.iid_p
        self._dup = params.duplicate_p
        burst = params.burst
        self._burst = burst.bad_fraction > 0.0
        self._p_gb = burst.p_good_to_bad
        self._bad_fraction = burst.bad_fraction
        self._stay_bad = 1.0 - burst.p_bad_to_good
        self._loss_bad, self._loss_good = burst.loss_bad, burst.loss_good
        delay = params.delay
        self._base = delay.base_s
        self._inv_c = 1.0 / delay.propagation_mps
        self._jitter = JITTERS.index(delay.jitter) if delay.jitter_s > 0.0 else 0
        self._jitter_s = delay.jitter_s
        self._jitter_bound = delay.jitter_trunc * delay.jitter_s
        self._fifo = delay.fifo
        queue = params.queue
        self._queued = math.isfinite(queue.bitrate_bps)
        self._capacity = queue.capacity
        self._s_per_byte = 8.0 / queue.bitrate_bps
        self._default_bytes = queue.message_bytes
        pl = params.pathloss
        self._snr_d0 = pl.tx_power_dbm - pl.ref_loss_db - pl.noise_dbm
        self._ten_n = 10.0 * pl.exponent
        self._d0 = pl.ref_distance_m
        self._shadow = pl.shadowing_db
        self._distance_p = self._distance_function(params)
        self._logdistance = params.model == "logdistance"

    @staticmethod
    def _distance_function(params: RadioParams) -> Callable[[float], float] | None:
        """A closure of the distance model on plain floats (``distance_loss`` is the reference)."""
        if params.model == "quadratic":
            k = params.loss.edge_p / params.range_m**2
            return lambda d: k * d * d
        if params.model == "ramp":
            start, edge = params.loss.ramp_start_m, params.loss.edge_p
            slope = edge / (params.range_m - start)
            return lambda d: 0.0 if d <= start else min(edge, slope * (d - start))
        return None  # disk: none; logdistance draws shadowing inline

    def _enqueue(self, t: float, sender: int, seq: int | None, size: int | None) -> float | None:
        """Departure time of the broadcast (sender, t, seq), or None when the queue is full."""
        queue = self._queues.get(sender)
        if queue is None:
            queue = self._queues[sender] = _SenderQueue()
        key = (t, seq)
        if queue.key == key:  # another receiver of the same broadcast: same decision
            return queue.depart
        queue.key = key
        finishes = queue.finishes
        while finishes and finishes[0] <= t:
            finishes.popleft()
        if len(finishes) >= self._capacity:
            queue.depart = None
            return None
        start = finishes[-1] if finishes else t
        queue.depart = start + (self._default_bytes if size is None else size) * self._s_per_byte
        finishes.append(queue.depart)
        return queue.depart

    def _drop(self, reason: str) -> Delivery:
        self.counters["dropped_" + reason] += 1
        return _DROPPED[reason]

    def transmit(
        self,
        t: float,
        sender: int,
        receiver: int,
        sender_pos: Vec3,
        receiver_pos: Vec3,
        *,
        seq: int | None = None,
        size_bytes: int | None = None,
    ) -> Delivery:
        """Decide the fate of one broadcast sent at time ``t`` from ``sender`` to ``receiver``.

        Call in time order of ``t``. ``seq`` tells apart two broadcasts of one sender at the
        same ``t`` and ``size_bytes`` overrides ``queue.message_bytes``; both matter only to the
        bitrate cap. Every returned time is ``>= t``.
        """
        self.counters["sent"] += 1
        if self._faults and sender in self._blackout:
            return self._drop("blackout")
        depart = t
        if self._queued:
            queued = self._enqueue(t, sender, seq, size_bytes)
            if queued is None:
                return self._drop("queue")
            depart = queued
        if self._faults:
            if receiver in self._blackout:
                return self._drop("blackout")
            if self._group.get(sender, -1) != self._group.get(receiver, -1):
                return self._drop("partition")
        # Written out (not math.dist) so the vectorized path computes the very same bits.
        dx = sender_pos[0] - receiver_pos[0]
        dy = sender_pos[1] - receiver_pos[1]
        dz = sender_pos[2] - receiver_pos[2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if not d <= self._range:  # negated so a NaN position is out of range, not delivered
            return self._drop("range")
        links = self.links
        i, j = links.of(sender), links.of(receiver)
        packet = int(links.count[i, j])
        links.count[i, j] = packet + 1
        key = draws.packet_key(int(links.key[i, j]), packet)
        if self._burst:
            # Loss from the current state, then one step of the chain: two draws every packet.
            state = int(links.bad[i, j])
            bad = draws.uniform(key, draws.BURST_START) < self._bad_fraction if state < 0 else state
            lost = draws.uniform(key, draws.BURST_LOSS) < (
                self._loss_bad if bad else self._loss_good
            )
            stay = draws.uniform(key, draws.BURST_STEP) < (self._stay_bad if bad else self._p_gb)
            links.bad[i, j] = stay
            if lost:
                return self._drop("burst")
        p = self._iid
        if self._logdistance:
            # Inline path_loss_db: SNR at d0 minus 10 n log10(d / d0), plus the shadowing draw.
            snr = self._snr_d0 - self._ten_n * float(np.log10(max(d, self._d0) / self._d0))
            if self._shadow > 0.0:
                snr += self._shadow * draws.normal(key, draws.SHADOW)
            p = 1.0 - (1.0 - p) * (1.0 - self._per(snr))
        elif self._distance_p is not None:
            p = 1.0 - (1.0 - p) * (1.0 - self._distance_p(d))
        if p > 0.0 and draws.uniform(key, draws.LOSS) < p:
            return self._drop("loss")
        self.counters["delivered"] += 1
        at = self._arrival(t, depart, d, key, 0)
        times: tuple[float, ...]
        if self._dup > 0.0 and draws.uniform(key, draws.DUPLICATE) < self._dup:
            self.counters["duplicated"] += 1
            at2 = self._arrival(t, depart, d, key, 1)
            times = (at, at2) if at <= at2 else (at2, at)
        else:
            times = (at,)
        if self._fifo:
            last = float(links.last_at[i, j])
            if times[0] < last:
                times = tuple(max(x, last) for x in times)
            links.last_at[i, j] = times[-1]
        return Delivery(times)

    def _per(self, snr_db: float) -> float:
        """``packet_error_rate`` with numpy's exp, as ``reach.packet_error_rate_array``."""
        pl = self._params.pathloss
        if pl.per_curve == "table":
            return packet_error_rate(snr_db, pl)
        z = (snr_db - pl.snr50_db) / pl.slope_db
        e = float(np.exp(-abs(z)))
        return e / (1.0 + e) if z >= 0.0 else 1.0 / (1.0 + e)

    def _arrival(self, t: float, depart: float, d: float, key: int, copy: int) -> float:
        delay = self._base + d * self._inv_c
        if self._jitter == 1:
            u = draws.uniform(key, draws.jitter_purpose(copy, 0))
            delay += self._jitter_s * (2.0 * u - 1.0)
        elif self._jitter == 2:
            attempt = 0
            x = self._jitter_s * draws.normal(key, draws.jitter_purpose(copy, 0))
            while abs(x) > self._jitter_bound:  # rejection keeps the exact truncated normal
                attempt += 1
                x = self._jitter_s * draws.normal(key, draws.jitter_purpose(copy, attempt))
            delay += x
        return max(t, depart + delay)

    # --- runtime faults and live changes --------------------------------------------------

    def partition(self, groups: Sequence[Sequence[int]]) -> None:
        """Cut every link between different groups (reason ``partition``) until ``heal``.

        UAVs named in no group form one more group together ("the rest"). Replaces any
        earlier partition; blackouts stay.
        """
        group: dict[int, int] = {}
        for index, members in enumerate(groups):
            for uav in members:
                if uav in group:
                    raise ValueError(f"groups: UAV {uav} is in more than one group")
                group[uav] = index
        self._group = group
        self._faults = bool(self._group or self._blackout)

    def blackout(self, uav: int) -> None:
        """Switch ``uav``'s radio off: it neither sends nor receives (reason ``blackout``)."""
        self._blackout.add(uav)
        self._faults = True

    def heal(self) -> None:
        """Remove every partition and blackout (parameters changed by ``update`` stay)."""
        self._group = {}
        self._blackout = set()
        self._faults = False

    def update(self, changes: Mapping[str, object] | None = None, /, **kw: object) -> RadioParams:
        """Change parameters live: ``update({"delay.base_s": 0.2})`` or ``update(range_m=30)``.

        Validates the whole new ``RadioParams`` first (on error nothing changes), then keeps
        every link's stream, burst state and FIFO time and every sender queue. Returns it.
        """
        params = self._params.with_changes({**(changes or {}), **kw})
        self._configure(params)
        return params

    def link_faults(self) -> tuple[frozenset[int], dict[int, int]]:
        """The UAVs blacked out, and each partitioned UAV's group (empty maps when healed)."""
        return frozenset(self._blackout), dict(self._group)

    def reach(self, pos_a: Vec3, pos_b: Vec3, a: int | None = None, b: int | None = None) -> bool:
        """Whether a link a-b is possible: an edge of the radio-reach graph.

        True when the distance is within ``range_m``, the median distance loss (no shadowing,
        bursts or i.i.d. loss) is at most ``reach_max_loss`` and, when the ids are given,
        neither UAV is blacked out and both are in the same partition group.
        """
        if a is not None and b is not None and self._faults:
            if a in self._blackout or b in self._blackout:
                return False
            if self._group.get(a, -1) != self._group.get(b, -1):
                return False
        d = math.dist(pos_a, pos_b)
        if not d <= self._range:
            return False
        return distance_loss(d, self._params) <= self._params.reach_max_loss
