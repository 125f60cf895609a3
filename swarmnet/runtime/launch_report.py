"""What a launched run reports at its end: the verdict (``swarmnet.runtime.verdict``), the
backfill segment after a recorder death, and ``runtime.json`` (pids, exit codes, events)."""

from __future__ import annotations

import resource
import sys
from typing import Any

from swarmnet.record import SIM_EPOCH_NS
from swarmnet.runtime.backfill import write_fill
from swarmnet.runtime.launch_state import LauncherState, uav_of
from swarmnet.runtime.verdict import coverage, data_gaps, fault_windows, infrastructure_failures
from swarmnet.transport.messages import UavStats


class ReportPart(LauncherState):
    """The launcher's end-of-run reports."""

    def _backfill(self) -> dict[str, Any] | None:
        """After a recorder death: write what no segment holds into one more (``backfill``)."""
        # A router outage swallows truth too (the UAVs publish it again when they hear the
        # radio again, but the recorder may have written those loops by then).
        kinds = ("record", *self.router_names)
        died = any(c.name in kinds and c.poll() not in (None, 0) for c in self.children)
        restarted = any(
            c.name in kinds and c is not self.services.get(c.name) for c in self.children
        )
        if self.options.out is None or not (died or restarted):
            return None
        if self.options.clock == "lockstep" or self.epoch is None:
            epoch_ns, base = SIM_EPOCH_NS, "lockstep"
        else:
            epoch_ns, base = round(self.epoch * 1e9), "realtime"
        path, samples = write_fill(
            self.options.out, self.scenario, self.archive, epoch_ns=epoch_ns, time_base=base
        )
        if path is not None:
            print(f"[backfill] run: {samples} sample(s) into {path.name}", file=sys.stderr)
        return {"segment": path.name if path else None, "samples": samples}

    def _verdict(self, metrics: dict[str, Any] | None, loops: int) -> list[str]:
        """Add ``faults``, ``coverage``, ``aborted`` to ``metrics``; the infrastructure failures."""
        seen = self.assembled.seen[:loops]
        lost = [self.assembled.column[u] for u, st in self.uavs.items() if st.lost]
        dead = sorted(self.supervisor.given_up)
        frozen = [
            (self.assembled.column[uid], r.t_s, r.duration_s)
            for r in self.injector.records
            if r.action == "stop" and (uid := uav_of(r.target)) in self.assembled.column
        ]
        excused = fault_windows(seen.shape, self.scenario.swarm.loop_period_s, frozen)
        failures = infrastructure_failures(
            aborted=self.aborted, gaps=data_gaps(seen, lost, excused), dead_services=dead
        )
        if metrics is not None:
            metrics["coverage"] = round(coverage(seen), 6)
            metrics["aborted"] = self.aborted
            metrics["faults"] = [r.as_json() for r in self.injector.records]
            metrics["infrastructure"] = failures
        return failures

    def _latest_stats(self) -> list[UavStats]:
        out = []
        for st in self.uavs.values():
            stats = st.final or st.stats
            if stats is not None:
                out.append(stats)
        return out

    def _runtime_report(self) -> dict[str, Any]:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        layout = self.layout
        return {
            "run": self.run_id,
            "clock": self.options.clock,
            "endpoint": layout.endpoints[0] if layout is not None else None,
            "endpoints": list(layout.endpoints) if layout is not None else [],
            "routers": self.options.routers,
            "radio_shards": self.options.radio_shards,
            "wall_s": self.clock.elapsed() - self._started_at,
            "children_cpu_s": usage.ru_utime + usage.ru_stime,
            # ``signals``: what the launcher sent each one (empty: it ended by itself).
            "processes": {
                c.name: {
                    "pid": c.popen.pid if c.popen else None,
                    "exit": c.poll(),
                    "signals": list(c.signals),
                }
                for c in self.children
            },
            "restarted": [
                {"name": c.name, "pid": c.popen.pid if c.popen else None, "exit": c.poll()}
                for c in self.children
                if c is not self.services.get(c.name) and c.uav_id is None
            ],
            "restarts": dict(self.supervisor.restarts),
            "uav_pids": {str(s.uav_id): s.pid for s in self._latest_stats()},
            # What each UAV's inbox refused (codec, hold, neighbour checks): 0 in a clean run.
            "uav_rejected": {str(s.uav_id): s.rejected for s in self._latest_stats()},
            "lost": sorted(uid for uid, st in self.uavs.items() if st.lost),
            "missing_samples": self.assembled.missing(),
            "events": self.events,
            "rejected": self.rejects.snapshot(),
            "security": self.security.report(),
        }
