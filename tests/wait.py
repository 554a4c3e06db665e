"""The one bounded wait of the test suite: poll a condition until it holds or a deadline passes."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def wait_until(
    predicate: Callable[[], T], *, timeout_s: float = 60.0, interval_s: float = 0.05, what: str = "condition"
) -> T:
    """Call ``predicate`` every ``interval_s`` until it returns a truthy value, and return that value.

    Raises:
        AssertionError: naming ``what`` when ``timeout_s`` passes first (a functional wait, not a timing test).
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(interval_s)
