"""Reports written by another process while the run goes on.

The online phase (perception, planning, the simulator) runs on one core; on a machine of
two, the other is idle meanwhile. The learning report's figures are some ten seconds
of matplotlib in ``lfd run``: written by a worker process beside the run they cost it
nothing (the worker's start, a second or two, is on the other core too).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from lfd.worker_process import start_worker

__all__ = ["BackgroundWriter"]


class BackgroundWriter:
    """A pool of one worker process for writing files beside the run, used as a context
    manager: its ``wait`` collects what was written, and leaving the context without
    waiting (an error, Ctrl-C) cancels what is still queued."""

    def __init__(self):
        self._pool = None
        self._pending = []

    def submit(self, what: str, function, *args) -> None:
        """Run ``function(*args)`` (picklable, at module level) in the worker; ``what``
        names it in :meth:`wait`'s report."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(1, mp_context=get_context("spawn"), initializer=start_worker)
        self._pending.append((what, self._pool.submit(function, *args)))

    def wait(self) -> list:
        """Wait for everything submitted; returns (what, result or the exception raised)
        of each, in order."""
        done = []
        for what, future in self._pending:
            try:
                done.append((what, future.result()))
            except Exception as err:  # reported by the caller, with what it was writing
                done.append((what, err))
        self._pending = []
        return done

    def __enter__(self) -> "BackgroundWriter":
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=exc[0] is not None)
