"""``cli.leave_signals``: SIGINT and SIGTERM raise ``KeyboardInterrupt`` within the block, even
where SIGINT was ignored (as a script's background job inherits it), and the handlers from
before are back after it."""

from __future__ import annotations

import os
import signal
import time

import pytest

from cli.leave_signals import interrupt_on_sigint_and_sigterm


def _deliver(signum: int) -> None:
    """Send ``signum`` to this process and give its Python handler the chance to run (it runs
    at the next bytecode after ``os.kill`` returns; 0.2 s is ample)."""
    os.kill(os.getpid(), signum)
    deadline = time.monotonic() + 0.2
    while time.monotonic() < deadline:  # the handler runs between two bytecodes of this loop
        time.sleep(0.01)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ignored_before_raises_keyboard_interrupt_within_and_is_ignored_again_after(
    signum: int,
) -> None:
    before = signal.signal(signum, signal.SIG_IGN)
    try:
        with pytest.raises(KeyboardInterrupt), interrupt_on_sigint_and_sigterm():
            _deliver(signum)
        assert signal.getsignal(signum) is signal.SIG_IGN
        _deliver(signum)  # ignored again: nothing happens
    finally:
        signal.signal(signum, before)


def test_the_handlers_from_before_are_back_after_the_block() -> None:
    def mine(_signum: int, _frame: object) -> None:
        pass

    before = {s: signal.signal(s, mine) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with interrupt_on_sigint_and_sigterm():
            assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
            assert signal.getsignal(signal.SIGTERM) is not mine
        assert signal.getsignal(signal.SIGINT) is mine
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        for s, handler in before.items():
            signal.signal(s, handler)
