"""The station's session: the online phase driven from a browser.

One thread, the cell thread, does everything that touches Drake, meshcat and the robot
database, one command at a time; the web server (:mod:`lfd.station.server`) only reads
the session's state (:meth:`StationSession.state`, plain data) and hands it commands
(:meth:`StationSession.command`). A session goes:

1. prepare: earlier runs that did not finish are reported and marked interrupted;
   demos are recorded if there are too few, a model is learned if none fits (progress);
2. a run: the changed scene perceived and shown in the live meshcat (each part in its
   identity's colour, each obstacle marked), the orders on offer listed;
3. the collaborator chooses an order or composes one (checked against the task's
   dependencies; a refused order shows why); it is adapted, planned and verified; the
   verdict per subtask, the report and the preview, the motion to play in meshcat;
4. Execute: the simulator runs the plan live in meshcat; after each subtask the part
   is fastened and the collaborator gives the go-ahead (the paper's confirmation in the
   virtual environment); Stop halts the cell where it is;
5. feedback on the order, stored: only orders rated positive are offered again;
   then a new run, the scene perceived afresh.

The browser that drives (:class:`Control`) is the only one whose commands count; when
it goes away (its tab closed: no polling for ``DRIVER_TIMEOUT_S``), a run under way stops
at the next boundary between subtasks and is recorded as interrupted.
"""

from __future__ import annotations

import json
import queue
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from workcell.errors import UserError

__all__ = ["StationOptions", "StationSession", "Control", "DRIVER_TIMEOUT_S"]

DRIVER_TIMEOUT_S = 6.0  # a driving browser that has not asked for the state this long is gone
_LOG_LINES = 40


@dataclass
class StationOptions:
    db: str = "lfd.db"
    out: str = "out"
    scenario: str | None = None  # the changed scene (default: lfd.run.DEFAULT_WORKING_SCENARIO)
    demo_scenario: str | None = None
    demos: int = 9
    seed: int = 0
    workers: int = 0
    frames: int = 9
    realtime_rate: float = 1.0  # how fast execution plays: 1 as the cell would move, 0 as fast as it can


class Control:
    """Which browser drives the cell: the first to take control, until it releases it or
    goes away; the others watch."""

    def __init__(self, timeout: float = DRIVER_TIMEOUT_S):
        self.timeout = timeout
        self._token, self._seen = None, 0.0
        self._lock = threading.Lock()

    def seen(self, token) -> None:
        with self._lock:
            if token is not None and token == self._token:
                self._seen = time.monotonic()

    def alive(self) -> bool:
        with self._lock:
            return self._token is not None and time.monotonic() - self._seen < self.timeout

    def take(self, token) -> bool:
        with self._lock:
            free = self._token is None or time.monotonic() - self._seen >= self.timeout
            if free or token == self._token:
                self._token, self._seen = token, time.monotonic()
                return True
            return False

    def release(self, token) -> None:
        with self._lock:
            if token == self._token:
                self._token = None

    def drives(self, token) -> bool:
        return token is not None and token == self._token and self.alive()

    def held(self) -> bool:
        return self.alive()


class StationSession:
    """The session's state and its cell thread."""

    def __init__(self, options: StationOptions):
        self.options = options
        self.out = Path(options.out)
        self.control = Control()
        self._lock = threading.Lock()
        self._state = {"stage": "starting", "message": "starting the cell ...", "log": [], "progress": None,
                       "earlier": [], "run": None, "scene": None, "orders": [], "refusal": None, "plan": None,
                       "execution": None, "feedback": None, "meshcat_url": None, "error": None}
        self._commands: queue.Queue = queue.Queue()
        self._go_ahead: queue.Queue = queue.Queue()
        self._halt = threading.Event()
        self.halt_reason = None  # why the cell was halted mid-motion
        self._thread = threading.Thread(target=self._cell, name="cell", daemon=True)

    # -- what the web server uses ---------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def state(self) -> dict:
        with self._lock:
            return json.loads(json.dumps(self._state))

    def command(self, name: str, **arguments) -> str | None:
        """Hand the cell a command; the reason it cannot take it now, or None."""
        stage = self.state()["stage"]
        allowed = {"order": ("choose", "refused", "verified"), "execute": ("verified",),
                   "continue": ("waiting",), "stop": ("executing", "waiting"),
                   "feedback": ("rate",), "new_run": ("done", "rate", "refused", "verified", "choose", "error")}
        if name not in allowed:
            return f"{name}: not a command of the station"
        if stage not in allowed[name]:
            return f"{name}: not now (the station is {stage.replace('_', ' ')})"
        if name == "stop":
            self.halt_reason = "Stop pressed"
            self._halt.set()
            self._go_ahead.put("stop")
            return None
        if name == "continue":
            self._go_ahead.put("continue")
            return None
        if name == "feedback":
            refused = _feedback_refused(arguments)
            if refused is not None:
                return refused
        self._commands.put((name, arguments))
        return None

    def shutdown(self) -> None:
        """The server is going away: halt the cell and record a run under way as interrupted."""
        self.halt_reason = "the station was shut down"
        self._halt.set()
        self._go_ahead.put("shutdown")
        self._commands.put(("shutdown", {}))
        self._thread.join(timeout=30)

    # -- the cell thread ----------------------------------------------------------------
    def _set(self, **changes) -> None:
        with self._lock:
            self._state.update(changes)

    def _say(self, text: str) -> None:
        with self._lock:
            self._state["message"] = text
            self._state["log"] = (self._state["log"] + [text])[-_LOG_LINES:]

    def _cell(self) -> None:
        from workcell.local_meshcat import local_meshcat

        from lfd.database import RobotDatabase
        from lfd.identification import originals_from_demos
        from lfd.station.run import StationRun

        try:
            meshcat = local_meshcat()
            self._set(meshcat_url=meshcat.web_url())
            with RobotDatabase(self.options.db) as db:
                model, demos = self._prepare(db)
                run = StationRun(self, db, model, originals_from_demos(demos.values()), meshcat)
                run.begin()
                while True:
                    name, arguments = self._commands.get()
                    if name == "shutdown":
                        run.interrupted("the station was shut down")
                        return
                    try:
                        run = run.handle(name, arguments)
                    except UserError as err:
                        self._set(stage="error", error=str(err))
                        self._say(f"refused: {err}")
        except BaseException as err:  # the page shows what broke; the terminal has the traceback
            traceback.print_exc()
            self._set(stage="error", error=f"{type(err).__name__}: {err}")

    def _prepare(self, db):
        from lfd.offline import ensure_demos, ensure_model
        from lfd.run_record import close_unfinished

        earlier = close_unfinished(db)
        runs = db.runs()
        if runs and runs[-1]["stage"] == "interrupted" and not earlier:
            last = runs[-1]
            by = last["summary"].get("interrupted_by", "an interruption")
            earlier.append(f"run {last['id']} was interrupted ({by}) after "
                           f"{', '.join(last['executed']) or 'nothing'}; not rated. This run starts the scene afresh.")
        self._set(earlier=earlier)
        self._set(stage="recording")
        demos = ensure_demos(db, self.options.demos, self.options.demo_scenario, self.options.seed,
                             self.options.workers, self._say,
                             lambda done, total: self.show_progress("recording demos", done, total))
        self._set(stage="learning", progress=None)
        model = ensure_model(db, demos, self.options.seed, self.out, self._say, progress=self.show_progress)
        self._set(progress=None)
        return model, demos

    def show_progress(self, label: str, done: int, total: int) -> None:
        """A long stage's progress bar on the page."""
        self._set(progress={"label": label, "done": done, "total": total})

    # -- what a run uses while it executes ------------------------------------------------
    def halting(self) -> bool:
        return self._halt.is_set()

    def wait_for_go_ahead(self) -> str:
        """The collaborator's answer after a subtask: "continue", "stop", or "gone" when the
        driving browser went away (its tab closed) while the cell waited."""
        while True:
            try:
                return self._go_ahead.get(timeout=0.2)
            except queue.Empty:
                if not self.control.alive():
                    return "gone"

    def fresh_run(self) -> None:
        """Before a run executes: no stop left over, no answer left over."""
        self._halt.clear()
        self.halt_reason = None
        while not self._go_ahead.empty():
            self._go_ahead.get_nowait()


def _feedback_refused(arguments: dict) -> str | None:
    """Why a feedback command cannot be stored as given, or None."""
    from lfd.sequences import SequenceError, check_comment

    if not isinstance(arguments.get("positive"), bool):
        return "feedback: say positive (true) or negative (false)"
    try:
        check_comment(arguments.get("comment", ""))
    except SequenceError as err:
        return f"feedback: {err}"
    return None
