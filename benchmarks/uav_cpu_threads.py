"""Part 3's counters of ``bench_uav_cpu.py``: every thread of a run's processes from ``/proc``.

CPU in user and kernel mode, context switches and run-queue wait per thread
(``/proc/<pid>/task/<tid>``), named by what the thread is in a UAV process
(``thread_group``) and summed by that name between two samples (``by_thread_group``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from bench_runtime import TICKS


@dataclass(frozen=True)
class ThreadSample:
    """One thread's counters from ``/proc/<pid>/task/<tid>``: CPU in user and kernel mode (s),
    voluntary and involuntary context switches (``status``), time on a CPU and waiting in the
    run queue (s) and time slices (``schedstat``)."""

    name: str
    user_s: float
    sys_s: float
    voluntary: int
    involuntary: int
    run_s: float
    wait_s: float
    slices: int

    def minus(self, before: ThreadSample) -> ThreadSample:
        return ThreadSample(
            self.name,
            self.user_s - before.user_s,
            self.sys_s - before.sys_s,
            self.voluntary - before.voluntary,
            self.involuntary - before.involuntary,
            self.run_s - before.run_s,
            self.wait_s - before.wait_s,
            self.slices - before.slices,
        )

    def plus(self, other: ThreadSample) -> ThreadSample:
        return ThreadSample(
            self.name,
            self.user_s + other.user_s,
            self.sys_s + other.sys_s,
            self.voluntary + other.voluntary,
            self.involuntary + other.involuntary,
            self.run_s + other.run_s,
            self.wait_s + other.wait_s,
            self.slices + other.slices,
        )


def thread_samples(pids: list[int]) -> dict[tuple[int, int], ThreadSample]:
    """Every thread of ``pids``, by (pid, tid)."""
    out = {}
    for pid in pids:
        for task in Path(f"/proc/{pid}/task").glob("*"):
            try:
                stat = (task / "stat").read_text()
                status = (task / "status").read_text()
                sched = (task / "schedstat").read_text().split()
            except OSError:
                continue
            name = stat[stat.index("(") + 1 : stat.rindex(")")]
            fields = stat.rsplit(")", 1)[1].split()
            switches = {
                key: int(value)
                for key, value in (line.split(":") for line in status.splitlines())
                if key.endswith("ctxt_switches")
            }
            out[pid, int(task.name)] = ThreadSample(
                name,
                int(fields[11]) / TICKS,
                int(fields[12]) / TICKS,
                switches["voluntary_ctxt_switches"],
                switches["nonvoluntary_ctxt_switches"],
                int(sched[0]) / 1e9,
                int(sched[1]) / 1e9,
                int(sched[2]),
            )
    return out


def thread_group(pid: int, tid: int, name: str) -> str:
    """What a UAV process's thread is: its main thread (the loop), the zenoh-python thread
    that runs our subscription callbacks, or one of Zenoh's runtimes (rx-0 and rx-1: the rx
    runtime's workers; "Watchdog Confir": the shared-memory watchdog)."""
    if name == "python":
        return "main (the loop)" if pid == tid else "python callbacks"
    return "zenoh " + name.split("-")[0].split()[0]


def by_thread_group(
    a: dict[tuple[int, int], ThreadSample], b: dict[tuple[int, int], ThreadSample]
) -> dict[str, ThreadSample]:
    """The counters between two samples, summed by ``thread_group`` (threads in both)."""
    out: dict[str, ThreadSample] = {}
    for key, after in b.items():
        if key in a:
            group = thread_group(*key, after.name)
            delta = after.minus(a[key])
            out[group] = out[group].plus(delta) if group in out else delta
    return out
