"""Counter-based random draws of the radio channel (pure: no state, no I/O, no clock).

Every draw is a pure function of (scenario seed, sender, receiver, packet number, purpose):
a splitmix64 hash of those five numbers, turned into a uniform in [0, 1). Nothing is consumed
from a stream, so deciding a tick's links one by one, all at once over numpy arrays, or split
into shards of receivers gives the same numbers (tests/unit/test_radio_batch.py proves it).

The scalar functions work on Python ints (masked to 64 bits) and the ``*_array`` ones on
``numpy.uint64`` arrays; they compute the same bits. Normal draws use numpy's ``log`` and
``cos`` in both forms (the standard library's differ from numpy's in the last bit).

The *packet number* of a link is how many packets of that link reached the channel's random
stages before (``swarmnet.radio.links.LinkState.count``): a property of the link alone.
"""

from __future__ import annotations

import hashlib

import numpy as np

MASK64 = (1 << 64) - 1
_GAMMA = 0x9E3779B97F4A7C15
_M1 = 0xBF58476D1CE4E5B9
_M2 = 0x94D049BB133111EB
_TO_UNIT = 2.0**-53

# Draw purposes: one number per use, so two uses of one packet never share a draw.
BURST_START = 1
"""The chain's state when a link is used for the first time (its stationary distribution)."""
BURST_LOSS = 2
BURST_STEP = 3
LOSS = 4
DUPLICATE = 5
SHADOW = 6
"""Two draws (6, 7): Box-Muller."""
JITTER = 8
"""``JITTER + 4 * attempt + 2 * copy + (0 | 1)``: the copy's jitter, redrawn on rejection."""


def jitter_purpose(copy: int, attempt: int) -> int:
    """First of the two draws of a copy's ``attempt``-th jitter (Box-Muller needs two)."""
    return JITTER + 4 * attempt + 2 * copy


def seed_key(seed: int) -> int:
    """64-bit key of a scenario seed (any int, negative or huge), the same on every platform."""
    text = f"swarmnet.radio/v2/{seed}".encode()
    return int.from_bytes(hashlib.blake2b(text, digest_size=8).digest(), "big")


def mix(z: int) -> int:
    """The splitmix64 output function of ``z + golden gamma`` (64-bit ints)."""
    z = (z + _GAMMA) & MASK64
    z = ((z ^ (z >> 30)) * _M1) & MASK64
    z = ((z ^ (z >> 27)) * _M2) & MASK64
    return z ^ (z >> 31)


def link_key(seed_64: int, sender: int, receiver: int) -> int:
    """Key of the directed link (sender, receiver); (j, i) has another key than (i, j)."""
    return mix(mix(seed_64 ^ (sender & MASK64)) ^ (receiver & MASK64))


def packet_key(key: int, packet: int) -> int:
    """Key of the link's ``packet``-th packet."""
    return mix(key ^ (packet & MASK64))


def uniform(packet_key_: int, purpose: int) -> float:
    """The uniform draw in [0, 1) for ``purpose`` of a packet (53 random bits)."""
    return (mix(packet_key_ ^ purpose) >> 11) * _TO_UNIT


def normal(packet_key_: int, purpose: int) -> float:
    """A standard normal draw (Box-Muller from draws ``purpose`` and ``purpose + 1``)."""
    u1 = uniform(packet_key_, purpose)
    u2 = uniform(packet_key_, purpose + 1)
    return float(np.sqrt(-2.0 * np.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2))


# --- the same over arrays ---------------------------------------------------------------------

_GAMMA_U = np.uint64(_GAMMA)
_M1_U = np.uint64(_M1)
_M2_U = np.uint64(_M2)
_S30, _S27, _S31, _S11 = (np.uint64(s) for s in (30, 27, 31, 11))


def mix_array(z: np.ndarray) -> np.ndarray:
    """``mix`` of every element of a uint64 array (wrapping arithmetic, as the scalar form)."""
    z = z + _GAMMA_U
    z = (z ^ (z >> _S30)) * _M1_U
    z = (z ^ (z >> _S27)) * _M2_U
    return z ^ (z >> _S31)


def link_key_array(seed_64: int, senders: np.ndarray, receivers: np.ndarray) -> np.ndarray:
    """``link_key`` of every (sender, receiver) pair of two broadcastable int arrays."""
    s = senders.astype(np.int64).astype(np.uint64)
    r = receivers.astype(np.int64).astype(np.uint64)
    return mix_array(mix_array(np.uint64(seed_64) ^ s) ^ r)


def packet_key_array(keys: np.ndarray, packets: np.ndarray) -> np.ndarray:
    """``packet_key`` of every (link key, packet number) pair of two broadcastable arrays."""
    return mix_array(keys ^ packets.astype(np.uint64))


def uniform_array(packet_keys: np.ndarray, purpose: int) -> np.ndarray:
    """``uniform`` of every packet key for draw ``purpose``: floats in [0, 1), as ``uniform``
    gives."""
    return (mix_array(packet_keys ^ np.uint64(purpose)) >> _S11).astype(np.float64) * _TO_UNIT


def normal_array(packet_keys: np.ndarray, purpose: int) -> np.ndarray:
    """``normal`` of every packet key for draw ``purpose``: standard normal deviates (Box-Muller
    over draws ``purpose`` and ``purpose + 1``)."""
    u1 = uniform_array(packet_keys, purpose)
    u2 = uniform_array(packet_keys, purpose + 1)
    return np.sqrt(-2.0 * np.log(1.0 - u1)) * np.cos(2.0 * np.pi * u2)
