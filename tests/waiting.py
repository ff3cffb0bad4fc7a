"""Waiting in tests: for an event, never for an amount of time.

A test waits until what it expects has happened, with a limit that only catches a hang. The
machines the suite runs on are shared: a step that takes milliseconds here can take seconds
beside other work, so no limit may be near how long the thing normally takes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")
HANG_S = 300.0  # far beyond anything a step or a test job takes, even on a machine busy with other work


def eventually(
    condition: Callable[[], T], timeout: float = HANG_S, what: str = "the condition", interval: float = 0.05
) -> T:
    """``condition()``'s first truthy value, polled until ``timeout`` (then an AssertionError)."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"{what} did not happen within {timeout:g} s")
        time.sleep(interval)
