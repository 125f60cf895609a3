"""A Zenoh error's text, without the Rust source line zenoh-python appends to it."""

from __future__ import annotations

import pytest

from swarmnet.transport.zenoh_config import zenoh_error_text


@pytest.mark.parametrize(
    ("raw", "text"),
    [
        (
            "Unable to connect to any of [Single(tcp/127.0.0.1:49471)]!  at "
            "/root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/zenoh/src/net/runtime/"
            "orchestrator.rs:447.",
            "Unable to connect to any of [Single(tcp/127.0.0.1:49471)]!",
        ),
        ("invalid key expression at src/keyexpr.rs:12", "invalid key expression"),
        ("no location here", "no location here"),
        ("the word at the end is not a source file", "the word at the end is not a source file"),
    ],
)
def test_the_rust_source_location_is_left_out(raw: str, text: str) -> None:
    assert zenoh_error_text(ValueError(raw)) == text
