"""What the suite's workers share when it runs on several cores (pytest-xdist, ``-n``).

Every worker is a process with session fixtures of its own. A fixture whose result is
files that take minutes to make (the first run's nine recorded demos) is built once for
all of them by :func:`built_once`: the first worker to need it builds it under a file
lock in the folder the workers share, the others wait for the lock and reuse the files.
Run serially (``-n 0`` or ``-p no:xdist``) the same code builds into the session's own
base temp folder.
"""

from __future__ import annotations

import json
import os
import shutil
import traceback
from pathlib import Path

import pytest
from filelock import FileLock

__all__ = ["built_once", "shared_folder", "BUILD_WAIT_S"]

BUILD_WAIT_S = 2400  # s a worker waits for another's build before it gives up (filelock.Timeout)


def shared_folder(tmp_path_factory) -> Path:
    """The folder every worker of this test session sees: the parent of a worker's base
    temp folder under xdist (one per session, never another session's), else the base
    temp folder itself."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def built_once(tmp_path_factory, name: str, build) -> tuple[Path, dict]:
    """``build`` run once in the test session, however many workers ask for it.

    Parameters
    ----------
    tmp_path_factory : pytest.TempPathFactory
    name : str
        The folder's name in :func:`shared_folder`.
    build : callable
        ``build(folder) -> dict``: fills the empty ``folder``; what it returns (JSON data)
        is handed to every worker with the folder.

    Returns
    -------
    folder : Path
        The folder ``build`` filled. Workers share it: a test copies what it changes.
    result : dict
        What ``build`` returned.
    """
    root = shared_folder(tmp_path_factory)
    folder, record = root / name, root / f"{name}.json"
    # A build takes minutes (more on a loaded machine): it is timed by its own subprocess
    # timeouts, not by pytest-timeout, which times the tests alone (timeout_func_only).
    with FileLock(root / f"{name}.lock", timeout=BUILD_WAIT_S):
        if not record.exists():
            shutil.rmtree(folder, ignore_errors=True)  # left by a worker killed while building
            folder.mkdir()
            try:
                result = {"built": build(folder)}
            except BaseException:  # a timeout too: the waiting workers report it rather than build again
                record.write_text(json.dumps({"failed": traceback.format_exc()}))
                raise
            record.write_text(json.dumps(result))
    done = json.loads(record.read_text())
    if "failed" in done:
        pytest.fail(f"building {name} failed in another worker:\n{done['failed']}", pytrace=False)
    return folder, done["built"]
