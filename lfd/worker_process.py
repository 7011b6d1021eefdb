"""What every worker process of our pools (demo recording, evaluation) does first.

A pool's workers are the command's children, and outlive it when it is killed rather
than interrupted (``kill``, a job scheduler's timeout): nothing then tells them to stop,
and they go on computing scenes no one will collect. Each worker watches its parent and
ends itself once the parent is gone.
"""

from __future__ import annotations

import os
import threading
import time

from lfd.logs import configure_from_environment

__all__ = ["start_worker"]

PARENT_CHECK_PERIOD = 1.0  # s


def start_worker() -> None:
    """Pool initializer: the command's log settings, and an end with the parent."""
    configure_from_environment()
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_PERIOD)
        os._exit(1)  # the parent is gone: no one will collect what this worker computes

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
