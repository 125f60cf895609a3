"""The launcher's watch over its children: lost UAVs, dead services restarted
(``swarmnet.runtime.supervisor``), faults fired and the processes each fault target names.

Service children are named as in ``swarmnet.runtime.layout``: ``router`` or ``router<r>``,
``radio`` or ``radio<k>``, ``record``. Fault targets are the same names (``recorder`` for
``record``), and ``radio`` / ``router`` name every shard / every router.
"""

from __future__ import annotations

import signal
from pathlib import Path

from swarmnet.runtime.children import Child, describe_exit, spawn
from swarmnet.runtime.launch_state import LauncherState, uav_of

_SETTLE_S = 0.5
"""A quiet end (an exit 0, a vanished token) counts as a loss only after this long: messages,
tokens and exit codes travel different paths and race each other."""
END_SETTLE_S = 3.0
"""Realtime, once the run is past its end: how long a quiet end waits instead. On a loaded host
the last truths and final reports reach the launcher seconds after the UAV processes ended by
themselves (96 UAVs on 2 cores: all 96 counted lost 0.5 s after their exit 0, while every
sample they sent arrived); it still ends before ``launch_phases.END_GRACE_S`` past the end."""
ROUTER_RECONNECT_S = 8.0
"""After a router restart, token losses are not UAV losses for this long: clients need
~3.5-4 s to reconnect and re-declare their tokens (DESIGN §8), twice that on a loaded host."""


def target_of(child_name: str) -> str:
    """The fault target of a service child (``record`` -> ``recorder``)."""
    return "recorder" if child_name == "record" else child_name


class WatchPart(LauncherState):
    """The launcher's supervision of its children and its fault targets."""

    # ------------------------------------------------------------------ services

    def _log_dir(self) -> Path | None:
        return self.options.out / "logs" if self.options.out is not None else None

    def _start_service(self, name: str, *, restart: bool = False) -> Child:
        # A restarted service logs to a file of its own: the dead one's log says why it died.
        assert self.layout is not None
        n = sum(1 for c in self.children if c.name == name)
        log_name = f"{name}.{n}" if restart else name
        epoch = self.epoch if restart and name in self.radio_names else None
        child = spawn(
            name, self.layout.service_args(name, epoch=epoch), log_dir=self._log_dir(),
            log_name=log_name,
        )  # fmt: skip
        self.children.append(child)
        self.services[name] = child
        return child

    def _respawn(self, name: str) -> Child:
        """The supervisor's hook: start ``name`` again and wait for its token."""
        if name in self.radio_names:
            # Counters restart at 0 in the new radio: keep the old one's.
            self.radio.replaced(self.radio_names.index(name))
        child = self._start_service(name, restart=True)
        target = target_of(name)
        if name in self.router_names:
            self._router_back_at = self.clock.elapsed()
            witness = self._witness(self.router_names.index(name))
            self._awaiting.setdefault(witness, set()).add(target)
        else:
            self._awaiting.setdefault(name, set()).add(target)
        return child

    def _witness(self, router: int) -> str:
        """A token that comes back once router ``router`` is back: a radio shard on it, else
        its first UAV."""
        assert self.layout is not None
        for k, name in enumerate(self.radio_names):
            if k % self.layout.routers == router:
                return name
        return next(
            f"uav{u}" for u in self.layout.uav_ids if self.layout.router_of_uav(u) == router
        )

    # ------------------------------------------------------------------ fault targets

    def _children_of(self, target: str) -> list[str]:
        if target == "recorder":
            return ["record"]
        if target == "radio":
            return list(self.radio_names)
        if target == "router":
            return list(self.router_names)
        return [target] if target in self.radio_names or target in self.router_names else []

    def pids_of(self, target: str) -> list[int]:
        """``Targets``: the running processes of a fault target."""
        uid = uav_of(target)
        if uid is not None:
            st = self.uavs.get(uid)
            children = [st.child] if st is not None else []
        else:
            children = [c for n in self._children_of(target) if (c := self.services.get(n))]
        return [c.pid for c in children if c.running]

    def restart(self, target: str) -> bool:
        """``Targets``: SIGTERM service ``target``; the supervisor starts it again at once."""
        running = [
            c for n in self._children_of(target) if (c := self.services.get(n)) and c.running
        ]
        for child in running:
            self.supervisor.request_restart(child.name)
            child.signal(signal.SIGTERM)
        return bool(running)

    # ------------------------------------------------------------------ the watch

    def _check_children(self) -> None:
        # A finished UAV's token may vanish, or its process be reaped, before its last truth
        # and report arrive, so a quiet end gets ``_SETTLE_S`` before it counts as a loss.
        now = self.clock.elapsed()
        last = self.scenario.loops - 1
        settle = _SETTLE_S
        if self.options.clock != "lockstep":
            t = self._sim_now()
            if t is not None and t >= self.scenario.duration_s:
                settle = END_SETTLE_S  # the UAVs are meant to end now: their news is on its way
        for uid, st in self.uavs.items():
            if st.lost or st.done:
                continue
            latest = self.assembled.latest.get(uid)
            if st.final is not None and latest is not None and latest.seq >= last:
                st.done = True
                continue
            code = st.child.poll()
            if code is not None:
                st.exited_at = st.exited_at if st.exited_at is not None else now
                if code != 0:
                    self._lose(uid, f"process {describe_exit(code)}")
                elif now - st.exited_at > settle:
                    self._lose(uid, "process ended before the last loop (exit 0)")
            elif st.gone_at is not None and now - st.gone_at > settle and self._routers_up(now):
                self._lose(uid, "liveliness token gone")
        if self._flying:
            return  # the supervisor watches the services
        for name, child in self.services.items():
            if child.poll() not in (None, 0) and name not in self._reported_services:
                self._reported_services.add(name)
                self._event("exited", None, f"{name} {describe_exit(child.poll())}")

    def _routers_up(self, now: float) -> bool:
        """Token losses mean UAV losses: every router runs and has been back long enough."""
        for name in self.router_names:
            router = self.services.get(name)
            if router is None or not router.running or self.supervisor.down(name):
                return False
        back = self._router_back_at
        return back is None or now - back > ROUTER_RECONNECT_S

    def _supervise(self) -> None:
        """Restart dead services, fire due faults; abort when the run cannot go on."""
        if not self._flying:
            return
        t = self._sim_now()
        if t is not None and t >= self.scenario.duration_s:
            # The radio and the recorder end by themselves at the end of the run.
            self._flying = False
            return
        self.injector.poll(t if t is not None else -1.0)
        lockstep = self.options.clock == "lockstep"
        if lockstep:
            # A lockstep run cannot replace its radio or router mid-tick: such a death ends it.
            for name in (*self.radio_names, *self.router_names):
                child = self.services.get(name)
                if child is not None and child.poll() not in (None, 0) and self.aborted is None:
                    self._abort(f"{name} {describe_exit(child.poll())} (lockstep: not restarted)")
                    self.supervisor.given_up.add(name)
        watched = {n: c for n, c in self.services.items() if n == "record" or not lockstep}
        before = set(self.supervisor.given_up)
        self.supervisor.poll(watched, self.clock.elapsed())
        self.services.update(watched)
        for name in sorted(self.supervisor.given_up - before):
            self.injector.target_lost(target_of(name), "died and stayed dead")
            if name in self.router_names and self.aborted is None:
                self._abort(f"the {name} died and was not restarted")
