"""Radio channel parameters: the scenario's ``[radio]`` table as frozen dataclasses.

Parameters are frozen dataclasses (the ``[radio]`` table and its sub-tables);
``__post_init__`` raises ``ValueError("field: must be ..., got ...")``. The defaults are the
ideal channel: unit disk of 50 m, no loss, no delay. ``RadioParams.with_changes`` applies
dotted-key changes with their types checked (``[radio]`` overrides, ``swarm radio ctl set``).
The channel that uses them is ``swarmnet.radio.channel``; see ``docs/radio.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any, TypeVar, get_type_hints

from swarmnet.core.validate import (
    coerce,
    finite,
    non_negative,
    one_of,
    positive,
    positive_or_inf,
    unit_interval,
)

MODELS = ("disk", "quadratic", "ramp", "logdistance")
JITTERS = ("none", "uniform", "normal")
PER_CURVES = ("logistic", "table")


@dataclass(frozen=True)
class LossParams:
    """Packet loss that does not come from bursts (``[radio.loss]``)."""

    iid_p: float = 0.0
    """Independent loss probability per packet, on top of any distance model."""
    edge_p: float = 1.0
    """``quadratic``/``ramp``: loss probability reached at ``range_m``."""
    ramp_start_m: float = 0.0
    """``ramp``: no distance loss up to here, then linear up to ``edge_p`` at ``range_m``."""

    def __post_init__(self) -> None:
        unit_interval("iid_p", self.iid_p)
        unit_interval("edge_p", self.edge_p)
        non_negative("ramp_start_m", self.ramp_start_m)


@dataclass(frozen=True)
class PathLossParams:
    """Log-distance path loss, log-normal shadowing and the PER curve (``[radio.pathloss]``).

    ``PL(d) = ref_loss_db + 10 * exponent * log10(max(d, ref_distance_m) / ref_distance_m)``,
    ``SNR = tx_power_dbm - PL(d) - X - noise_dbm`` with ``X ~ N(0, shadowing_db)`` drawn per
    packet, and the packet error rate is ``per_curve(SNR)``.
    """

    tx_power_dbm: float = 20.0
    ref_distance_m: float = 1.0
    ref_loss_db: float = 40.05
    """Free-space loss at 1 m and 2.4 GHz: 20 log10(4 pi / lambda)."""
    exponent: float = 3.0
    shadowing_db: float = 4.0
    noise_dbm: float = -95.0
    per_curve: str = "logistic"
    """``logistic``: ``1 / (1 + exp((SNR - snr50_db) / slope_db))``; ``table``: linear
    interpolation of ``table_per`` over ``table_snr_db`` (clamped at the ends)."""
    snr50_db: float = 10.0
    slope_db: float = 1.0
    table_snr_db: tuple[float, ...] = ()
    table_per: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for name in ("tx_power_dbm", "ref_loss_db", "noise_dbm", "snr50_db"):
            finite(name, getattr(self, name))
        positive("ref_distance_m", self.ref_distance_m)
        positive_or_inf("exponent", self.exponent)
        non_negative("shadowing_db", self.shadowing_db)
        positive_or_inf("slope_db", self.slope_db)
        one_of("per_curve", self.per_curve, PER_CURVES)
        if self.per_curve == "table":
            snr, per = self.table_snr_db, self.table_per
            if len(snr) < 2 or len(snr) != len(per):
                raise ValueError(
                    f"table_per: must have as many (>= 2) entries as table_snr_db, "
                    f"got {len(per)} and {len(snr)}"
                )
            for value in snr:
                finite("table_snr_db", value)
            if any(b <= a for a, b in zip(snr, snr[1:], strict=False)):
                raise ValueError(f"table_snr_db: must be strictly increasing, got {snr}")
            for value in per:
                unit_interval("table_per", value)


@dataclass(frozen=True)
class BurstParams:
    """Gilbert-Elliott bursts per directed link (``[radio.burst]``); off when bad_fraction = 0.

    The chain steps once per packet on the link. ``mean_burst_len`` is the mean number of
    consecutive packets spent in the bad state (``1 / P(bad -> good)``), ``bad_fraction`` the
    stationary share of packets in the bad state. With ``loss_bad = 1`` and ``loss_good = 0``
    these are the mean loss-run length and the long-run loss rate.
    """

    bad_fraction: float = 0.0
    mean_burst_len: float = 4.0
    loss_bad: float = 1.0
    loss_good: float = 0.0

    def __post_init__(self) -> None:
        if not 1.0 <= self.mean_burst_len < math.inf:
            raise ValueError(f"mean_burst_len: must be finite and >= 1, got {self.mean_burst_len}")
        limit = self.mean_burst_len / (self.mean_burst_len + 1.0)
        # P(good -> bad) = bad_fraction / ((1 - bad_fraction) * mean_burst_len) must be <= 1.
        if not 0.0 <= self.bad_fraction <= limit:
            raise ValueError(
                f"bad_fraction: must be in [0, mean_burst_len / (mean_burst_len + 1) = "
                f"{limit:.4g}], got {self.bad_fraction}"
            )
        unit_interval("loss_bad", self.loss_bad)
        unit_interval("loss_good", self.loss_good)

    @property
    def p_good_to_bad(self) -> float:
        """Per-packet transition probability good -> bad."""
        return self.bad_fraction / ((1.0 - self.bad_fraction) * self.mean_burst_len)

    @property
    def p_bad_to_good(self) -> float:
        """Per-packet transition probability bad -> good."""
        return 1.0 / self.mean_burst_len


@dataclass(frozen=True)
class DelayParams:
    """Delay ``base_s + d / propagation_mps + jitter``, clamped at >= 0 (``[radio.delay]``).

    Jitter is symmetric around zero (as netem): ``uniform`` on ``[-jitter_s, +jitter_s]``,
    ``normal`` is N(0, jitter_s) truncated to ``+-jitter_trunc * jitter_s``. Keep ``base_s`` at
    least the jitter bound if the distribution must not be distorted by the clamp at zero.
    """

    base_s: float = 0.0
    propagation_mps: float = math.inf
    """Propagation speed for the ``d / c`` term; ``inf`` (default) leaves it out so the ideal
    channel delivers at exactly ``t``; ``SPEED_OF_LIGHT_MPS`` is 299792458."""
    jitter: str = "none"
    jitter_s: float = 0.0
    jitter_trunc: float = 2.0
    fifo: bool = False
    """Per-link FIFO: a delivery is never scheduled before the link's previous one."""

    def __post_init__(self) -> None:
        non_negative("base_s", self.base_s)
        positive_or_inf("propagation_mps", self.propagation_mps)
        one_of("jitter", self.jitter, JITTERS)
        non_negative("jitter_s", self.jitter_s)
        # Below ~0.1 sigma the rejection sampler would spin on ~92 % rejections.
        if not 0.1 <= self.jitter_trunc < math.inf:
            raise ValueError(f"jitter_trunc: must be finite and >= 0.1, got {self.jitter_trunc}")


@dataclass(frozen=True)
class QueueParams:
    """Per-sender bitrate cap with a bounded FIFO queue (``[radio.queue]``); off at inf."""

    bitrate_bps: float = math.inf
    message_bytes: int = 200
    """Size of one broadcast when the caller does not pass ``size_bytes``."""
    capacity: int = 16
    """Broadcasts held by a sender (the one on air included); a full queue drops the new one."""

    def __post_init__(self) -> None:
        positive_or_inf("bitrate_bps", self.bitrate_bps)
        if self.message_bytes < 1:
            raise ValueError(f"message_bytes: must be >= 1, got {self.message_bytes}")
        if self.capacity < 1:
            raise ValueError(f"capacity: must be >= 1, got {self.capacity}")


_SECTIONS: dict[str, type] = {
    "loss": LossParams,
    "pathloss": PathLossParams,
    "burst": BurstParams,
    "delay": DelayParams,
    "queue": QueueParams,
}


@dataclass(frozen=True)
class RadioParams:
    """Parameters of the channel; the scenario's ``[radio]`` table maps onto these fields."""

    model: str = "disk"
    """Distance model: ``disk`` | ``quadratic`` | ``ramp`` | ``logdistance``."""
    range_m: float = 50.0
    """Hard cutoff in every model: a receiver farther than this never hears the sender."""
    duplicate_p: float = 0.0
    """Probability that a delivered packet arrives twice (second copy with its own delay)."""
    reach_max_loss: float = 0.5
    """``reach``: a link counts when its median distance loss is at most this."""
    loss: LossParams = LossParams()
    pathloss: PathLossParams = PathLossParams()
    burst: BurstParams = BurstParams()
    delay: DelayParams = DelayParams()
    queue: QueueParams = QueueParams()

    def __post_init__(self) -> None:
        one_of("model", self.model, MODELS)
        positive_or_inf("range_m", self.range_m)
        unit_interval("duplicate_p", self.duplicate_p)
        unit_interval("reach_max_loss", self.reach_max_loss)
        for name, kind in _SECTIONS.items():
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{name}: must be a {kind.__name__}, got {getattr(self, name)!r}")
        if self.model in ("quadratic", "ramp") and math.isinf(self.range_m):
            raise ValueError(f"range_m: must be finite for model {self.model!r}, got inf")
        if self.model == "ramp" and not self.loss.ramp_start_m < self.range_m:
            raise ValueError(
                f"loss.ramp_start_m: must be < range_m ({self.range_m}), "
                f"got {self.loss.ramp_start_m}"
            )

    def with_changes(self, changes: Mapping[str, object]) -> RadioParams:
        """A validated copy with ``changes`` applied; keys are dotted paths below ``[radio]``.

        ``{"range_m": 30, "delay.base_s": 0.2, "loss": {"iid_p": 0.1}}`` all work; values are
        checked against the field's type (ints are accepted for floats, lists for tuples).
        Errors name the path: ``delay.base_s: must be finite and >= 0, got -1.0``.
        """
        top: dict[str, object] = {}
        nested: dict[str, dict[str, object]] = {}
        for key, value in changes.items():
            head, _, rest = key.partition(".")
            if head in _SECTIONS and rest:
                nested.setdefault(head, {})[rest] = value
            elif head in _SECTIONS and isinstance(value, Mapping):
                nested.setdefault(head, {}).update(value)
            elif head in _SECTIONS and not isinstance(value, _SECTIONS[head]):
                raise ValueError(f"{head}: must be a table, got {value!r}")
            elif rest:
                raise ValueError(f"{key}: unknown key")
            else:
                top[head] = value
        for section, sub in nested.items():
            base = top.get(section, getattr(self, section))
            top[section] = _replace_checked(base, sub, prefix=f"{section}.")
        return _replace_checked(self, top, prefix="")


_P = TypeVar("_P", bound=Any)


def _replace_checked(obj: _P, changes: Mapping[str, object], prefix: str) -> _P:
    hints = get_type_hints(type(obj))
    names = [f.name for f in fields(obj)]
    checked: dict[str, object] = {}
    for key, value in changes.items():
        if key not in names:
            raise ValueError(f"{prefix}{key}: unknown key (known: {', '.join(names)})")
        checked[key] = coerce(value, hints[key], prefix + key)
    try:
        return replace(obj, **checked)
    except ValueError as err:
        raise ValueError(f"{prefix}{err}") from None


def params_from_mapping(table: Mapping[str, object]) -> RadioParams:
    """Build ``RadioParams`` from a ``[radio]`` TOML table (nested tables or dotted keys)."""
    return RadioParams().with_changes(table)
