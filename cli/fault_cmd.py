"""``swarm fault``: inject a fault into a running ``swarm run`` from another terminal.

The live form of the scenario's ``[[faults]]`` (``swarmnet.faults``): a request on
``swarm/RUN/fault/ctl`` that the launcher applies at once and answers with a ``fault`` event
(also in the dashboard's event log, ``run.mcap`` and ``metrics.json`` ``faults``). The run id
and the router endpoint are printed by ``swarm run`` when it starts.
"""

from __future__ import annotations

import argparse
import contextlib
import queue
import secrets
from collections.abc import Callable
from typing import Any

Handler = Callable[[argparse.Namespace], int]


def register(sub: Any) -> dict[str, Handler]:
    """Add the ``fault`` sub-parser to ``sub``; return its handler."""
    from cli import security_opts
    from cli.common import endpoint, positive, run_id
    from swarmnet.faults import ACTIONS

    p = sub.add_parser(
        "fault",
        help="inject a fault into a running swarm run (kill, stop, restart, cpu_hog)",
        description=(
            "Ask the launcher of run RUN to apply ACTION to TARGET now, as a [[faults]] entry "
            "of the scenario would be: kill (SIGKILL), stop (SIGSTOP for --duration, then "
            "SIGCONT), restart (a service: SIGTERM and start again), cpu_hog (target host: one "
            "busy process per core for --duration)."
        ),
        epilog="Exit codes: 0 applied, 2 bad input or refused, 3 no answer from the launcher.",
    )
    p.add_argument(
        "--connect", required=True, type=endpoint, metavar="ENDPOINT", help="router, tcp/HOST:PORT"
    )
    p.add_argument(
        "--run", required=True, type=run_id, metavar="RUN", help="run id (printed by swarm run)"
    )
    security_opts.add_options(p)
    p.add_argument("action", choices=ACTIONS, help="what to do")
    p.add_argument("target", help="uav<K>, radio, router, recorder, or host (cpu_hog)")
    p.add_argument("--duration", type=float, default=0.0, metavar="S", help="stop, cpu_hog")
    p.add_argument(
        "--timeout", type=positive, default=5.0, metavar="S", help="wait S s for the answer"
    )
    return {"fault": cmd_fault}


def cmd_fault(args: argparse.Namespace) -> int:
    """``swarm fault``: send one request to the run's launcher, print its answer; exit code."""
    from cli.common import err, out
    from cli.security_opts import client_config
    from swarmnet.errors import ConfigError
    from swarmnet.exit_codes import EXIT_BAD_INPUT, EXIT_INFRASTRUCTURE, EXIT_OK
    from swarmnet.faults import FaultSpec
    from swarmnet.runtime.fault_ctl import encode_request, fault_ctl_key, source_tag
    from swarmnet.transport import codec, keys
    from swarmnet.transport.messages import RunEvent
    from swarmnet.transport.rejects import RejectCounter
    from swarmnet.transport.zenoh import ZenohBus

    try:
        spec = FaultSpec(0.0, args.action, args.target, args.duration)
    except ValueError as e:
        raise ConfigError(f"{e}") from None
    seq = secrets.randbelow(2**62)
    marker = f"({source_tag(seq)})"
    answers: queue.SimpleQueue[str] = queue.SimpleQueue()
    rejects = RejectCounter()

    def on_event(key: str, payload: bytes) -> None:
        event = rejects.decode(key, payload, RunEvent)
        if event is not None and event.kind == "fault" and marker in event.detail:
            answers.put(event.detail)

    # The run's controller identity (found by run id), the one swarm radio ctl presents.
    extra = client_config(args, "controller")
    bus = ZenohBus(
        mode="client", connect=[args.connect], congestion="block", open_timeout_s=5.0, extra=extra
    )
    try:
        bus.subscribe(keys.events(args.run), on_event)
        # A token of the run seen means our session's routes are up: a put sent sooner
        # may reach nobody. (Every process of a run may be down, so wait only a while.)
        seen: queue.SimpleQueue[bool] = queue.SimpleQueue()
        bus.subscribe_alive(keys.all_alive(args.run), lambda _k: seen.put(True), lambda _k: None)
        with contextlib.suppress(queue.Empty):
            seen.get(timeout=min(2.0, args.timeout))
        bus.put(fault_ctl_key(args.run), codec.encode(encode_request(seq, spec)))
        try:
            answer = answers.get(timeout=args.timeout)
        except queue.Empty:
            err.print(f"error: no answer from the run {args.run!r} in {args.timeout:g} s")
            return EXIT_INFRASTRUCTURE
    finally:
        bus.close()
    if "refused" in answer or "not applied" in answer:
        err.print(f"[bold red]error:[/] {answer}")
        return EXIT_BAD_INPUT
    out.print(answer)
    return EXIT_OK
