"""Where Drake's and the libraries' own messages go: a log file, and the console only when asked.

Drake reports through Python's ``logging`` (logger ``drake``): "Meshcat listening for
connections at ..." for every meshcat it starts (nothing is served to anyone from a
static preview), and a warning on every plant with a half space that deformable contact
does not support it. A user needs neither on the console. :func:`configure` sends them
to ``lfd.log`` beside the robot database and shows only errors, or everything with
``--verbose``. Worker processes (recording, evaluation) read the same settings from the
environment (:func:`configure_from_environment`, a pool initializer).
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

import pydrake.common  # noqa: F401  (pydrake sets up its logger when imported; we reconfigure it)

__all__ = ["configure", "configure_from_environment", "LOG_NAME"]

LOG_NAME = "lfd.log"
_ENV_FILE, _ENV_VERBOSE = "LFD_LOG_FILE", "LFD_VERBOSE"
_FORMAT = "%(asctime)s %(process)d %(name)s %(levelname)s: %(message)s"


def configure(verbose: bool = False, folder: str | Path | None = None) -> Path | None:
    """Route Drake's messages to ``folder/lfd.log`` (when the folder exists) and to the
    console: all of them when ``verbose``, else only critical ones. Returns the log
    file's path."""
    log_file = None if folder is None or not Path(folder).is_dir() else Path(folder) / LOG_NAME
    os.environ[_ENV_VERBOSE] = "1" if verbose else ""
    os.environ[_ENV_FILE] = "" if log_file is None else str(log_file.resolve())
    _apply(verbose, log_file)
    return log_file


def configure_from_environment() -> None:
    """In a worker process: the settings the command's process chose."""
    file = os.environ.get(_ENV_FILE)
    if _ENV_VERBOSE in os.environ:
        _apply(bool(os.environ.get(_ENV_VERBOSE)), Path(file) if file else None)


def _apply(verbose: bool, log_file: Path | None) -> None:
    drake = logging.getLogger("drake")
    for handler in list(drake.handlers):
        drake.removeHandler(handler)
    drake.setLevel(logging.INFO)
    drake.propagate = False
    console = logging.StreamHandler(sys.stderr)
    # Drake's errors that matter surface as exceptions; those it logs and goes on from
    # (Toppra found no parameterization: lfd times the segment otherwise) are the log's.
    console.setLevel(logging.INFO if verbose else logging.CRITICAL)
    console.setFormatter(logging.Formatter("%(name)s %(levelname)s: %(message)s"))
    drake.addHandler(console)
    if log_file is not None:
        to_file = logging.FileHandler(log_file, delay=True)
        to_file.setFormatter(logging.Formatter(_FORMAT))
        drake.addHandler(to_file)
