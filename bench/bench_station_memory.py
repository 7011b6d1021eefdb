"""The station's resident set over many runs in one process, as a shift at the station
would run them.

    python bench/bench_station_memory.py --db DB [--runs 50] [--out FOLDER]

Drives :class:`lfd.station.session.StationSession` in this process through the commands
the browser sends (the same code path as ``lfd station``): each run perceives the
changed scene, plans the first order on offer, executes it (``--realtime-rate`` 0: as
fast as it can) with the go-ahead after every subtask, rates it positive and starts the
next run. ``DB`` is copied first (its demos are read, never written); the first run
learns the model. After each run it prints the run's number, its wall time and the
resident set (``/proc/self/statm``), and at the end the growth after the first run.
Run from another checkout's tree (``PYTHONPATH=/path/to/tree``) it measures that tree.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from lfd.station.session import StationOptions, StationSession

_PAGE_BYTES = os.sysconf("SC_PAGE_SIZE")
_STAGE_TIMEOUT_S = 900.0


def resident_mb() -> float:
    """This process's resident set now (MB)."""
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * _PAGE_BYTES / 1e6


def wait_for(session: StationSession, *stages: str) -> dict:
    """The session's state once its stage is one of ``stages``; an error stops the bench."""
    deadline = time.monotonic() + _STAGE_TIMEOUT_S
    while time.monotonic() < deadline:
        state = session.state()
        if state["stage"] in stages:
            return state
        if state["stage"] == "error":
            raise SystemExit(f"the station failed: {state['error']}")
        time.sleep(0.05)
    raise SystemExit(f"the station never reached {stages}: it is {session.state()['stage']}")


def send(session: StationSession, name: str, arguments: dict | None = None) -> None:
    refused = session.command(name, arguments)
    if refused is not None:
        raise SystemExit(refused)


def one_run(session: StationSession) -> None:
    """A run from the orders on offer to its rating, as the browser drives it."""
    state = wait_for(session, "choose")
    send(session, "order", {"sequence_id": state["orders"][0]["id"]})
    wait_for(session, "verified")
    send(session, "execute")
    while wait_for(session, "waiting", "rate")["stage"] == "waiting":
        waiting_for = session.state()["execution"]["waiting_for"]
        send(session, "continue")
        while session.state()["execution"]["waiting_for"] == waiting_for:
            time.sleep(0.02)
    send(session, "feedback", {"positive": True, "comment": ""})
    wait_for(session, "done")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--db", required=True, help="a database with demos (copied, never written)")
    parser.add_argument("--runs", type=int, default=50, help="runs in the one station")
    parser.add_argument("--out", help="the station's folder (default: a temporary one, removed)")
    args = parser.parse_args()
    folder = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench_station_memory_"))
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(args.db, folder / "lfd.db")
    session = StationSession(StationOptions(db=str(folder / "lfd.db"), out=str(folder / "out"), realtime_rate=0.0))
    session.start()
    sizes = []
    try:
        for run in range(1, args.runs + 1):
            started = time.perf_counter()
            if run > 1:
                send(session, "new_run")
            one_run(session)
            sizes.append(resident_mb())
            print(f"run {run:3d}  {time.perf_counter() - started:6.1f} s  RSS {sizes[-1]:7.0f} MB  "
                  f"growth since run 1 {sizes[-1] - sizes[0]:+6.0f} MB", flush=True)
    finally:
        session.shutdown()
        if not args.out:
            shutil.rmtree(folder, ignore_errors=True)
    if len(sizes) > 1:
        print(f"growth after the first run: {sizes[-1] - sizes[0]:+.0f} MB over {len(sizes) - 1} runs "
              f"({(sizes[-1] - sizes[0]) / (len(sizes) - 1):+.1f} MB a run)")


if __name__ == "__main__":
    main()
