"""The end of a launched run: every child gone, in order, with bounded waits.

UAVs first (each ends by itself after its last loop), then the radio shards (each ends by
itself: lockstep after the last tick, realtime a second past the end), then the recorder (which
ends after the last loop), the routers last, on a SIGTERM: everyone else closes its session
while they still route. Whoever is late gets SIGTERM, then SIGKILL (``children.stop_all``);
``runtime.json`` lists the signals each child was sent.
"""

from __future__ import annotations

from swarmnet.runtime.children import stop_all, wait_all
from swarmnet.runtime.launch_messages import MessagesPart

UAV_END_S = 2.0
UAV_END_PER_UAV_S = 0.05
"""Each UAV ends by itself after its last loop; on 2 loaded cores 50 of them closing their
sessions at once took more than 2 s (they ended with -15): 2 s + 0.05 s per UAV."""
RADIO_END_S = 4.0
"""A realtime radio relays 1 s past the end (``RadioConfig.linger_s``), then closes."""
RADIO_FINAL_STATS_S = 3.0
"""How long the launcher waits for the final stats of the shards that ended by themselves: they
are put as the shard closes and cross the router after its exit, behind whatever else is queued;
on a loaded host that took longer than the 0.2 s the launcher used to give them."""


class StopPart(MessagesPart):
    """The launcher's shutdown of every child."""

    def _shutdown(self, *, fast: bool) -> None:
        """Every child gone, with bounded waits: ~2.5 s worst case when ``fast``."""
        self._flying = False
        self.injector.close()  # a stopped process must be able to end, hogs end now
        if not self.children:
            return
        routers = [c for c in self.children if c.name in self.router_names]
        others = [c for c in self.children if c.name not in self.router_names]
        if fast:
            stop_all(others, self.clock, term_s=1.5, kill_s=0.5)
            stop_all(routers, self.clock, term_s=0.3, kill_s=0.2)
            return
        uavs = [st.child for st in self.uavs.values()]
        wait_all(uavs, UAV_END_S + UAV_END_PER_UAV_S * len(uavs), self.clock)
        stop_all(uavs, self.clock)
        radios = [c for n in self.radio_names if (c := self.services.get(n)) is not None]
        if radios:
            # A radio ends by itself: lockstep after the last tick, realtime ``linger_s``
            # (1 s) past the end of the run, so every late frame is still relayed.
            wait_all(radios, RADIO_END_S, self.clock)
            stop_all(radios, self.clock)
            self._await_radio_finals()
        record = self.services.get("record")
        if record is not None:
            wait_all([record], 3.0, self.clock)
            stop_all([record], self.clock)
        stop_all(routers, self.clock, term_s=2.0, kill_s=0.5)

    def _await_radio_finals(self) -> None:
        """Handle messages until every shard that exited 0 has its final stats counted.

        A shard that exited 0 sent them before it ended; one that was stopped or killed may
        not have, and is not waited for. Without this the run's radio counters could be a
        shard's last periodic ones, up to a second of decisions short.
        """
        ended = {
            k
            for k, name in enumerate(self.radio_names)
            if (child := self.services.get(name)) is not None and child.poll() == 0
        }
        limit = self.clock.elapsed() + RADIO_FINAL_STATS_S
        self._drain(0.2)
        while not ended <= self.radio.finished() and self.clock.elapsed() < limit:
            self._drain(0.05)
