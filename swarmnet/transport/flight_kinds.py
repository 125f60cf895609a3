"""The flight-data kinds on the wire (odom, tx, rx, truth): each one's encoder next to its
decoder, so a field cannot change on one end only (``docs/formats.md`` lists the keys).

``swarmnet.transport.codec`` dispatches to them through ``ENCODERS`` and ``DECODERS``; the
decoders get the header's ``src``, ``seq`` and ``t`` already checked. The odometry decoders
take the fast path of ``plainly_valid_odometry`` first: it is every message of a realtime run.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from swarmnet.core.types import Odometry
from swarmnet.transport.messages import RADIO_ID, RxBatch, TruthState, TxFrame
from swarmnet.transport.rx_rows import (
    RxRows,
    decode_columns,
    decode_rows,
    due_column,
    odometry_record,
    pack_due,
    unpack_due,
)
from swarmnet.transport.validate import (
    MAX_BATCH,
    MAX_DISTANCE_M,
    MAX_NEIGHBOURS,
    MAX_STAMP_S,
    OVERSIZE,
    SENDER,
    Rejected,
    check_due_times,
    check_health,
    check_id_list,
    check_int,
    check_number,
    check_odometry,
    check_opt_number,
    check_position,
    check_seq,
    check_stamp,
    check_uav_id,
    check_velocity,
    plainly_valid_odometry,
)
from swarmnet.transport.wire import Decoder, field, header

# ----------------------------------------------------------------------------- encoding


def _enc_odometry(m: Odometry) -> dict[str, Any]:
    o = check_odometry(m)
    d = header("odom", o.uav_id, o.seq, o.stamp)
    d["p"] = o.position
    d["vel"] = o.velocity
    return d


def _enc_tx(m: TxFrame) -> dict[str, Any]:
    o = check_odometry(m.odometry)
    d = header("tx", o.uav_id, o.seq, o.stamp)
    d["p"] = o.position
    d["vel"] = o.velocity
    d["tp"] = check_position(m.true_position, "true_position")
    return d


def _enc_rx(m: RxBatch) -> dict[str, Any]:
    if len(m.odometry) > MAX_BATCH:
        raise Rejected(OVERSIZE, f"odometry: {len(m.odometry)} entries > {MAX_BATCH}")
    d = header("rx", RADIO_ID, check_seq(m.seq), check_stamp(m.stamp))
    d["dst"] = check_uav_id(m.receiver, "receiver")
    d["o"] = b"".join(map(odometry_record, m.odometry))
    if m.due:
        d["due"] = pack_due(check_due_times(m.due, len(m.odometry), "due"))
    return d


def _enc_truth(m: TruthState) -> dict[str, Any]:
    d = header("truth", check_uav_id(m.uav_id, "uav_id"), check_seq(m.seq), check_stamp(m.stamp))
    d["p"] = check_position(m.position, "position")
    d["vel"] = check_velocity(m.velocity, "velocity")
    # Optional fields are omitted rather than sent as nil: smaller, and decode accepts both.
    if m.neighbours is not None:
        d["nn"] = check_int(m.neighbours, "neighbours", 0, MAX_NEIGHBOURS)
    if m.nearest_neighbour_m is not None:
        d["dn"] = check_number(m.nearest_neighbour_m, "nearest_neighbour_m", 0.0, MAX_DISTANCE_M)
    if m.nearest_obstacle_m is not None:
        d["do"] = check_number(m.nearest_obstacle_m, "nearest_obstacle_m", 0.0, MAX_DISTANCE_M)
    if m.neighbour_age_s is not None:
        d["age"] = check_number(m.neighbour_age_s, "neighbour_age_s", 0.0, MAX_STAMP_S)
    if m.health is not None:
        d["h"] = check_health(m.health)
    if m.odom_position is not None:
        d["op"] = check_position(m.odom_position, "odom_position")
    if m.neighbour_ids is not None:
        d["ni"] = check_id_list(m.neighbour_ids, "neighbour_ids")
    if m.heard_ids is not None:
        d["hi"] = check_id_list(m.heard_ids, "heard_ids")
    return d


# ----------------------------------------------------------------------------- decoding


def _dec_odometry(d: dict[str, Any], src: int, seq: int, t: float) -> Odometry:
    p, v = field(d, "p"), field(d, "vel")
    if plainly_valid_odometry(src, seq, t, p, v):
        return Odometry(src, seq, t, p, v)  # type: ignore[arg-type]
    return Odometry(src, seq, t, check_position(p, "p"), check_velocity(v, "vel"))


def _dec_tx(d: dict[str, Any], src: int, seq: int, t: float) -> TxFrame:
    return TxFrame(_dec_odometry(d, src, seq, t), check_position(field(d, "tp"), "tp"))


def _dec_rx(d: dict[str, Any], src: int, seq: int, t: float) -> RxBatch:
    if src != RADIO_ID:
        raise Rejected(SENDER, f"rx batch from {src}, only the radio ({RADIO_ID}) may send it")
    odometry = decode_rows(field(d, "o"), "o")
    due = d.get("due")
    due_times = () if due is None else unpack_due(due, len(odometry), "due")
    receiver = check_uav_id(field(d, "dst"), "dst")
    return RxBatch(receiver, seq, t, odometry, due_times)


def dec_rx_rows(d: dict[str, Any], src: int, seq: int, t: float) -> RxRows:
    """``_dec_rx`` with the entries as columns (``rx_rows.RxRows``): same checks, same order."""
    if src != RADIO_ID:
        raise Rejected(SENDER, f"rx batch from {src}, only the radio ({RADIO_ID}) may send it")
    rows = decode_columns(field(d, "o"), "o")
    due = d.get("due")
    due_times = _NO_DUE if due is None else due_column(due, len(rows), "due")
    receiver = check_uav_id(field(d, "dst"), "dst")
    return RxRows(receiver, seq, t, rows, due_times)


_NO_DUE = np.zeros(0)


def _dec_truth(d: dict[str, Any], src: int, seq: int, t: float) -> TruthState:
    nn = d.get("nn")
    return TruthState(
        src,
        seq,
        t,
        check_position(field(d, "p"), "p"),
        check_velocity(field(d, "vel"), "vel"),
        neighbours=None if nn is None else check_int(nn, "nn", 0, MAX_NEIGHBOURS),
        nearest_neighbour_m=check_opt_number(d.get("dn"), "dn", MAX_DISTANCE_M),
        nearest_obstacle_m=check_opt_number(d.get("do"), "do", MAX_DISTANCE_M),
        neighbour_age_s=check_opt_number(d.get("age"), "age", MAX_STAMP_S),
        health=None if d.get("h") is None else check_health(d["h"]),
        odom_position=None if d.get("op") is None else check_position(d["op"], "op"),
        neighbour_ids=None if d.get("ni") is None else check_id_list(d["ni"], "ni"),
        heard_ids=None if d.get("hi") is None else check_id_list(d["hi"], "hi"),
    )


ENCODERS: dict[type, Callable[[Any], dict[str, Any]]] = {
    Odometry: _enc_odometry,
    TxFrame: _enc_tx,
    RxBatch: _enc_rx,
    TruthState: _enc_truth,
}
# kind -> (message type, decoder, whether the header src must be a UAV id)
DECODERS: dict[str, tuple[type, Decoder, bool]] = {
    "odom": (Odometry, _dec_odometry, True),
    "tx": (TxFrame, _dec_tx, True),
    "rx": (RxBatch, _dec_rx, False),
    "truth": (TruthState, _dec_truth, True),
}
