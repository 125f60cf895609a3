"""After an outage a UAV publishes its kept truths again, and once more a little later."""

from __future__ import annotations

from swarmnet.config import load_scenario
from swarmnet.runtime.lost_link import TruthBuffer
from swarmnet.runtime.uav_link import REPEAT_AGAIN_S, TruthRepeats


class _Link:
    """A ``LinkWatch`` whose outage is set by hand."""

    def __init__(self) -> None:
        self.outage_from: float | None = None

    def take_outage(self) -> float | None:
        since, self.outage_from = self.outage_from, None
        return since


def test_an_outage_s_truths_go_out_as_the_radio_returns_and_once_more_later() -> None:
    scenario = load_scenario("worlds/nav_3d_5.toml")
    rate = scenario.swarm.loop_rate_hz
    truths = TruthBuffer(keep=1000)
    for k in range(100):
        truths.add(k, f"truth {k}".encode())
    link, repeats = _Link(), TruthRepeats()
    assert repeats.due(link, truths, scenario, 1, 5.0) == []  # type: ignore[arg-type]
    link.outage_from = 7.0
    first = repeats.due(link, truths, scenario, 1, 8.0)  # type: ignore[arg-type]
    assert first == truths.since(round(6.0 * rate))
    assert repeats.due(link, truths, scenario, 1, 8.0 + REPEAT_AGAIN_S / 2) == []  # type: ignore[arg-type]
    # The restarted router's mesh link may have been down for the first: the same truths again.
    again = repeats.due(link, truths, scenario, 1, 8.0 + REPEAT_AGAIN_S)  # type: ignore[arg-type]
    assert again == first
    assert repeats.due(link, truths, scenario, 1, 20.0) == []  # type: ignore[arg-type]
