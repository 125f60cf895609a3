"""``swarm radio ctl``: change the radio channel of a running swarm from another terminal.

It shares the ``radio`` command word: ``route_ctl`` makes the radio parser hand an argument
list starting with ``ctl`` to ``ctl_parser``. The command sends one ``RadioControl`` and waits
for the radio's answer (a ``radio`` ``RunEvent`` naming the control's sequence number).
"""

from __future__ import annotations

import argparse
import tomllib
from collections.abc import Sequence
from typing import Any

from cli.common import client_bus, err, link_options, out, positive
from cli.help_text import RADIO_CTL_EXAMPLES, with_examples


def ctl_parser(parser_class: type[argparse.ArgumentParser]) -> argparse.ArgumentParser:
    """The parser of ``swarm radio ctl``."""
    ctl = parser_class(
        prog="swarm radio ctl",
        description=(
            "Change the radio channel of a running swarm: sent as a RadioControl message on "
            "swarm/RUN/radio/ctl; the radio applies it at its next tick and answers with a "
            "radio event (also in the dashboard's event log and the recording)."
        ),
        epilog="Exit codes: 0 applied, 2 bad input or refused, 3 no answer from the radio.",
    )
    link_options(ctl)
    ctl.add_argument(
        "--timeout", type=positive, default=5.0, metavar="S", help="wait S s for the answer"
    )
    actions = ctl.add_subparsers(dest="ctl_action", metavar="ACTION", required=True)
    part = actions.add_parser("partition", help="cut the links between groups of UAVs")
    part.add_argument(
        "groups", nargs="+", metavar="IDS", help="a group as comma-separated ids, e.g. 0,1,2"
    )
    black = actions.add_parser("blackout", help="switch one UAV's radio off")
    black.add_argument("uav", type=int, metavar="K", help="the UAV id")
    actions.add_parser("heal", help="remove every partition and blackout")
    set_ = actions.add_parser("set", help="change [radio] parameters, e.g. loss.iid_p=0.3")
    set_.add_argument("changes", nargs="+", metavar="KEY=VALUE", help="dotted [radio] keys")
    with_examples(ctl, RADIO_CTL_EXAMPLES)
    return ctl


def route_ctl(radio: argparse.ArgumentParser, ctl: argparse.ArgumentParser) -> None:
    """Let ``swarm radio ctl ...`` reach ``ctl``; any other ``swarm radio ...`` is unchanged."""
    parse = radio.parse_known_args

    def parse_known_args(
        args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        if args and list(args)[0] == "ctl":
            parsed = ctl.parse_args(list(args)[1:], namespace)
            parsed.radio_ctl = True
            return parsed, []
        return parse(args, namespace)

    setattr(radio, "parse_known_args", parse_known_args)  # noqa: B010 (an instance override)


def _ctl_message(args: argparse.Namespace) -> Any:
    """The ``RadioControl`` of the command line; ``ConfigError`` with one clear line if bad."""
    import secrets

    from swarmnet.errors import ConfigError
    from swarmnet.radio.params import RadioParams
    from swarmnet.radio.schedule import RadioEvent
    from swarmnet.transport.messages import MAX_UAV_ID, RadioControl

    groups: tuple[tuple[int, ...], ...] = ()
    uav: int | None = None
    changes: dict[str, Any] = {}
    action = args.ctl_action
    if action == "partition":
        parsed = []
        for text in args.groups:
            try:
                ids = tuple(int(x) for x in text.split(","))
            except ValueError:
                raise ConfigError(
                    f"partition: a group is comma-separated UAV ids like 0,1,2, got {text!r}"
                ) from None
            parsed.append(ids)
        groups = tuple(parsed)
    elif action == "blackout":
        uav = args.uav
    elif action == "set":
        for item in args.changes:
            key, sep, text = item.partition("=")
            if not sep or not key.strip():
                raise ConfigError(f"set: expected KEY=VALUE, got {item!r}")
            try:
                value = tomllib.loads(f"v = {text}")["v"]
            except tomllib.TOMLDecodeError:
                value = text  # a bare word is a string (model=ramp)
            changes[key.strip()] = value
        try:  # unknown keys and wrong types are caught here; the radio checks the rest
            RadioParams().with_changes(changes)
        except ValueError as e:
            raise ConfigError(f"set: {e}") from None
    for g in groups:
        for x in g:
            if not 0 <= x <= MAX_UAV_ID:
                raise ConfigError(f"partition: UAV ids are 0..{MAX_UAV_ID}, got {x}")
    if uav is not None and not 0 <= uav <= MAX_UAV_ID:
        raise ConfigError(f"blackout: UAV ids are 0..{MAX_UAV_ID}, got {uav}")
    normalised = tuple(
        sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in changes.items())
    )
    try:
        RadioEvent(0.0, action, groups, uav, normalised)
    except ValueError as e:
        raise ConfigError(f"{action}: {e}") from None
    return RadioControl(secrets.randbelow(2**62), 0.0, action, groups, uav, normalised)


def cmd_radio_ctl(args: argparse.Namespace) -> int:
    """``swarm radio ctl``: send one control, wait for the radio's answer."""
    import queue

    from swarmnet.exit_codes import EXIT_BAD_INPUT, EXIT_INFRASTRUCTURE
    from swarmnet.runtime.clock import RealtimeClock
    from swarmnet.transport import codec, keys
    from swarmnet.transport.messages import RunEvent
    from swarmnet.transport.rejects import RejectCounter

    msg = _ctl_message(args)
    answers: queue.SimpleQueue[str] = queue.SimpleQueue()
    radio_up: queue.SimpleQueue[bool] = queue.SimpleQueue()
    prefix = f"ctl {msg.seq}:"
    rejects = RejectCounter()

    def on_event(key: str, payload: bytes) -> None:
        event = rejects.decode(key, payload, RunEvent)
        if event is not None and event.kind == "radio" and event.detail.startswith(prefix):
            answers.put(event.detail[len(prefix) :].strip())

    clock = RealtimeClock()
    # --timeout bounds the whole command, the connection included: an unreachable router
    # used to hold it for the session's own 30 s before --timeout began.
    start = clock.elapsed()
    bus = client_bus(args, user="controller", congestion="block", open_timeout_s=args.timeout)
    try:
        bus.subscribe(keys.events(args.run), on_event)

        # ``radio``, or shard 0 (``radio0``) of a sharded radio: the one that answers.
        def on_radio(key: str) -> None:
            if keys.parse_service(key) in ("radio", "radio0"):
                radio_up.put(True)

        radios = f"{keys.ALIVE_ROOT}/{args.run}/svc/radio$*/alive"
        bus.subscribe_alive(radios, on_radio, lambda _k: None)
        deadline = start + args.timeout
        try:
            radio_up.get(timeout=max(0.0, deadline - clock.elapsed()))
        except queue.Empty:
            err.print(f"error: no radio of run {args.run!r} at {args.connect} ({args.timeout:g} s)")
            return EXIT_INFRASTRUCTURE
        bus.put(keys.radio_ctl(args.run), codec.encode(msg))
        try:
            answer = answers.get(timeout=max(0.1, deadline - clock.elapsed()))
        except queue.Empty:
            err.print(f"error: the radio did not answer within {args.timeout:g} s")
            return EXIT_INFRASTRUCTURE
    finally:
        bus.close()
    if answer.startswith("refused"):
        err.print(f"[bold red]error:[/] radio {answer}")
        return EXIT_BAD_INPUT
    out.print(f"radio {answer}")
    return 0
