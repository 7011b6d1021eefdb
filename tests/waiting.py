"""Waiting for what a test needs to see rather than for a time: on a machine busy with
other work (the suite's other worker, other people) a sleep that was long enough is not."""

from __future__ import annotations

import time

__all__ = ["until"]


def until(condition, what: str, timeout: float = 60.0, every: float = 0.1):
    """``condition()``'s first true value, asked every ``every`` seconds; an
    AssertionError naming ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not (value := condition()):
        assert time.monotonic() < deadline, f"{what}: not within {timeout:g} s"
        time.sleep(every)
    return value
