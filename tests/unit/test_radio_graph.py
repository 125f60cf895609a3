"""The radio graph (``/swarm/radio``): links, lost links, radio events, and Foxglove's schema."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from foxglove_check import to_foxglove
from mcap.reader import make_reader

from swarmnet.config import load_scenario
from swarmnet.radio_graph import (
    CUT,
    HELD,
    MUTUAL,
    ONE_WAY,
    RadioGraph,
    classify,
    cut_by,
    entity,
    line_list,
    links,
)
from swarmnet.record import RunRecorder
from swarmnet.sim import simulate

REPO = Path(__file__).resolve().parents[2]
POS = {0: (0.0, 0.0, 5.0), 1: (10.0, 0.0, 5.0), 2: (0.0, 10.0, 5.0), 3: (10.0, 10.0, 5.0)}


def update_of(graph: RadioGraph, *args: Any) -> dict[str, Any]:
    return json.loads(graph.loop(*args))  # type: ignore[no-any-return]


def segments(line: dict[str, Any]) -> set[tuple[tuple[float, ...], tuple[float, ...]]]:
    """A LINE_LIST's segments: every two indices into its points (record format 3)."""
    pts = [(p["x"], p["y"], p["z"]) for p in line["points"]]
    assert len(set(pts)) == len(pts), "each UAV is one point"
    ends = [pts[i] for i in line["indices"]]
    return {(ends[i], ends[i + 1]) for i in range(0, len(ends), 2)}


def seg(a: int, b: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    return (POS[a], POS[b])


def test_links_mutual_one_way_and_unknown_uavs() -> None:
    # 0<->1 both ways, 2 hears 0 only, 3 hears a UAV 9 that has no position this loop.
    nbrs = {0: [1], 1: [0], 2: [0], 3: [9]}
    assert links(nbrs, POS) == ([(0, 1)], [(0, 2)])


def test_loop_draws_links_then_the_lost_ones() -> None:
    graph = RadioGraph()
    first = update_of(graph, 5_000_000_000, POS, {0: [1, 2], 1: [0], 2: [0]})
    (links_entity,) = first["entities"]
    assert links_entity["id"] == "links" and links_entity["lifetime"] == {"sec": 0, "nsec": 0}
    mutual, one_way, held = links_entity["lines"]
    assert held["points"] == []
    assert mutual["color"] == MUTUAL and one_way["color"] == ONE_WAY
    assert segments(mutual) == {seg(0, 1), seg(0, 2)} and segments(one_way) == set()
    # Next loop 0 no longer hears 2 and 2 no longer hears 0: that link is lost, 0-1 stays.
    second = update_of(graph, 5_100_000_000, POS, {0: [1], 1: [0], 2: []})
    ids = [e["id"] for e in second["entities"]]
    assert ids == ["links", "lost/5100000000"]
    lost = second["entities"][1]
    assert lost["lifetime"] == {"sec": 1, "nsec": 0}
    assert lost["lines"][0]["color"] == CUT and segments(lost["lines"][0]) == {seg(0, 2)}
    assert second["entities"][0]["timestamp"] == {"sec": 5, "nsec": 100_000_000}


def test_links_entity_text_is_what_json_dumps_would_write() -> None:
    """The per-loop entity is formatted by hand for speed: it must be the dict's JSON."""
    nbrs = {0: [1, 2], 1: [0], 2: [], 3: [2]}
    text = RadioGraph().loop(1_234_567_890_123, POS, nbrs)
    mutual, one_way = links(nbrs, POS)
    expected = entity(
        1_234_567_890_123,
        "links",
        lines=[
            line_list(mutual, POS, MUTUAL, 2.0),
            line_list(one_way, POS, ONE_WAY, 2.0),
            line_list([], POS, HELD, 2.0),
        ],
    )
    assert json.loads(text) == {"deletions": [], "entities": [expected]}
    assert text == json.dumps(json.loads(text), separators=(",", ":")).encode()
    # With who was heard this loop: the rest of the table is drawn grey.
    heard = {0: [1], 1: [], 2: [], 3: [2]}
    text = RadioGraph().loop(1_234_567_890_123, POS, nbrs, heard)
    lines = json.loads(text)["entities"][0]["lines"]
    assert [segments(line) for line in lines] == [set(), {seg(0, 1), seg(2, 3)}, {seg(0, 2)}]
    assert lines[2]["color"] == HELD


def test_classify_heard_against_the_table() -> None:
    table = {0: [1, 2, 3], 1: [0], 2: [0], 3: [0]}
    # 0 and 1 heard each other, 2 heard 0 only, 3 and 0 are in each other's table unheard.
    heard = {0: [1], 1: [0], 2: [0], 3: []}
    assert classify(table, heard, POS) == ([(0, 1)], [(0, 2)], [(0, 3)])
    assert classify(table, None, POS) == ([(0, 1), (0, 2), (0, 3)], [], [])


def test_radio_events_draw_the_links_they_cut() -> None:
    linked = {(0, 1), (0, 2), (1, 3), (2, 3)}
    assert cut_by("partition [0,1] [2,3]", linked) == ([(0, 2), (1, 3)], {0, 1, 2, 3})
    # A UAV in no group is cut off from everyone.
    assert cut_by("partition [0,1,2]", linked) == ([(1, 3), (2, 3)], {0, 1, 2})
    assert cut_by("blackout UAV 3", linked) == ([(1, 3), (2, 3)], {3})
    assert cut_by("heal", linked) is None
    assert cut_by("set loss.iid_p=0.3", linked) is None
    assert cut_by("blackout UAV 3 refused: no such UAV", linked) is None

    graph = RadioGraph()
    everyone = {0: [1, 2], 1: [0, 3], 2: [0, 3], 3: [1, 2]}
    update_of(graph, 0, POS, everyone)
    graph.event("blackout UAV 3")
    update = update_of(graph, 100_000_000, POS, {0: [1, 2], 1: [0], 2: [0], 3: []})
    event = next(e for e in update["entities"] if e["id"].startswith("radio_event/"))
    assert segments(event["lines"][0]) == {seg(1, 3), seg(2, 3)}
    (text,) = event["texts"]
    assert text["text"] == "radio: blackout UAV 3"
    assert text["pose"]["position"] == {"x": 10.0, "y": 10.0, "z": 8.0}  # above UAV 3
    # Drawn once: the next loop has no event entity.
    later = update_of(graph, 200_000_000, POS, {0: [1, 2], 1: [0], 2: [0], 3: []})
    assert [e["id"] for e in later["entities"]] == ["links"]


def test_recorded_radio_graph_matches_neighbours_and_foxglove_schemas(tmp_path: Path) -> None:
    """split_merge (a partition at 0 s, healed at 20 s), recorded: every /swarm/radio and
    /swarm/scene message decodes as Foxglove's SceneUpdate, every loop's links are its
    neighbour sets, and the partition is drawn with the links it cut."""
    scenario = load_scenario(REPO / "worlds" / "split_merge.toml", duration_s=25.0)
    path = tmp_path / "run.mcap"
    with RunRecorder(path, scenario.meta()) as rec:
        simulate(scenario, recorder=rec)
    radio: list[dict[str, Any]] = []
    neighbours: list[dict[str, Any]] = []
    states: list[dict[str, Any]] = []
    with path.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            obj = json.loads(message.data)
            if schema is not None and schema.name.startswith("foxglove."):
                to_foxglove(schema.name, obj)  # raises if a field or type is not Foxglove's
            if channel.topic == "/swarm/radio":
                assert schema is not None and schema.name == "foxglove.SceneUpdate"
                radio.append(obj)
            elif channel.topic == "/swarm/neighbours":
                neighbours.append(obj)
            elif channel.topic == "/swarm/states":
                states.append(obj)
    assert len(radio) == len(neighbours) == scenario.loops
    for update, nbrs, st in zip(radio, neighbours, states, strict=True):
        pos = {
            u["id"]: (u["position"]["x"], u["position"]["y"], u["position"]["z"])
            for u in st["uavs"]
        }
        table = {n["id"]: n["ids"] for n in nbrs["neighbours"]}
        heard = {n["id"]: n["heard"] for n in nbrs["neighbours"]}
        drawn = update["entities"][0]["lines"]
        for line, pairs in zip(drawn, classify(table, heard, pos), strict=True):
            assert len(line["indices"]) == 2 * len(pairs)
            assert len(line["points"]) == len({uav for pair in pairs for uav in pair})
        # A UAV hears only neighbours it holds.
        assert all(set(heard[i]) <= set(table[i]) for i in table)
    # The halves never hear each other before the heal, and do after it.
    halves = lambda pairs: [p for p in pairs if (p[0] < 3) != (p[1] < 3)]  # noqa: E731
    loop_19s, last = round(19.0 * scenario.swarm.loop_rate_hz), len(radio) - 1
    assert halves(_pairs(neighbours[loop_19s])) == []
    assert halves(_pairs(neighbours[last]))
    texts = [t["text"] for u in radio for e in u["entities"] for t in e["texts"]]
    assert texts == ["radio: partition [0,1,2] [3,4,5]", "radio: heal"]


def _pairs(nbrs: dict[str, Any]) -> set[tuple[int, int]]:
    return {(min(n["id"], j), max(n["id"], j)) for n in nbrs["neighbours"] for j in n["ids"]}


class _Tap(RunRecorder):
    """A recorder (to no file) that also counts the loop's (heard both ways, one way, held)."""

    counts = (0, 0, 0)

    def loop_arrays(self, loop, t, ids, values, neighbours, heard=None):  # type: ignore[no-untyped-def]
        # Both engines come here (RunRecorder.loop converts its dicts to these arrays).
        pos = {u: tuple(p) for u, p in zip(ids, values[:, 0:3].tolist(), strict=True)}
        if loop > 0:
            table, got = neighbours.lists(), None if heard is None else heard.lists()
            new = [len(pairs) for pairs in classify(table, got, pos)]
            self.counts = tuple(a + b for a, b in zip(self.counts, new, strict=True))
        super().loop_arrays(loop, t, ids, values, neighbours, heard)


def test_heard_shows_the_radio_at_work() -> None:
    """Ideal channel: after the first loop everyone hears everyone every loop. With 30 % loss
    some neighbours go unheard in a loop while still in the table (grey), as many as lost."""
    counts = {}
    for loss in (0.0, 0.3):
        scenario = load_scenario(
            REPO / "worlds" / "nav_planar_5.toml",
            duration_s=5.0,
            overrides=[f"radio.loss.iid_p={loss}"],
        )
        with _Tap(None, scenario.meta()) as rec:
            simulate(scenario, recorder=rec)
        counts[loss] = rec.counts
    assert counts[0.0] == (10 * (scenario.loops - 1), 0, 0)
    mutual, one_way, held = counts[0.3]
    assert one_way > 0 and held > 0
    # Of 20 directed links a loop, ~30 % unheard: a link is unheard in one direction with
    # p = 0.3, so mutual ~ 0.49, one-way ~ 0.42, both unheard (held) ~ 0.09 of the pairs.
    total = 10 * (scenario.loops - 1)
    assert 0.4 < mutual / total < 0.6 and 0.3 < one_way / total < 0.5 and held / total < 0.2


def test_node_takes_heard_once_and_ignores_old_or_duplicate_odometry() -> None:
    from swarmnet.core.geometry import ObstacleField
    from swarmnet.node import UavNode

    scenario = load_scenario(REPO / "worlds" / "nav_planar_5.toml")
    field = ObstacleField(scenario.obstacles)
    a, b, c = (UavNode.create(scenario, uid, field) for uid in (0, 1, 2))
    frame_b, frame_c = b.broadcast(0.0), c.broadcast(0.0)
    a.hear([frame_b.odometry, frame_c.odometry, frame_b.odometry], 0.0)
    assert a.take_heard() == (1, 2) and a.take_heard() == ()
    a.hear([frame_b.odometry], 0.05)  # the same message again (a duplicate): not news
    assert a.take_heard() == ()
    a.hear([b.broadcast(0.1).odometry], 0.1)
    assert a.take_heard() == (1,)
