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
4. Execute: the simulator runs the plan live in meshcat, paced at the chosen rate, the
   page following it (:mod:`lfd.station.live`: the simulated time, the action under way,
   the timeline); after each subtask the part is fastened, and once the view shows it the
   collaborator gives the go-ahead for the next subtask, named and marked in the view
   (the paper's confirmation in the virtual environment); Stop halts the cell where it
   is and the page says what it left (:mod:`lfd.station.stop_summary`);
5. feedback on the order, stored: only orders rated positive are offered again;
   then a new run, the scene perceived afresh.

The browser that drives (:class:`Control`) is the only one whose commands count; when
it goes away (its tab closed: no polling for ``DRIVER_TIMEOUT_S``), a run under way stops
at the next boundary between subtasks and is recorded as interrupted.

A command is taken once: the check that the station may take it now and the mark that
it is taken happen under one lock, so a second Execute (a double click) is refused 409
while the first runs. Whatever a command raises is shown on the page (stage "error",
the traceback in the terminal) and the cell thread goes on: New run starts afresh.
Each new run first checks the model: one made stale (a demo it was learned from
disabled or deleted) or learned from other demos than the enabled ones is replaced by
one learned now, and the page says so. Ctrl-C ends every stage within seconds: a
recording stops between demos and its workers are ended (whole demos are kept), and
learning and planning stop at their next progress step.
"""

from __future__ import annotations

import gc
import hmac
import json
import queue
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from lfd.camera_process import CameraProcess
from lfd.database import RobotDatabase
from lfd.demo import Demo
from lfd.identification import originals_from_demos
from lfd.learning import LearnedModel, newest_model
from lfd.offline import ensure_demos, ensure_model
from lfd.process_memory import give_back_free_memory, limit_allocator_arenas
from lfd.recording import RecordingCancelled
from lfd.run_record import close_unfinished
from lfd.sequences import SequenceError, check_comment
from lfd.station.run import StationRun
from workcell.errors import UserError
from workcell.files import OwnedFolder, folder_in_use
from workcell.local_meshcat import local_meshcat

if TYPE_CHECKING:
    from lfd.rgbd_bags import SceneBag

__all__ = ["StationOptions", "StationSession", "Control", "DRIVER_TIMEOUT_S", "StationShutdown"]

# A driving browser that has not asked for the state this long is gone. A closed tab says
# so at once (its pagehide beacon); this is for one that vanished silently, and it is long
# enough for a tab in the background (browsers slow its timers to one a second) or a
# machine so loaded that the page's polls wait.
DRIVER_TIMEOUT_S = 30.0
_LOG_LINES = 40
_IDLE_LOOK_S = 0.25  # s between the cell thread's looks at the 3-D view while it waits for a command
_SHUTDOWN_WAIT_S = 10.0  # how long the server waits for the cell thread to stop before it exits anyway
# Commands the cell thread takes from its queue.
_QUEUED = ("order", "execute", "feedback", "new_run", "come_back", "plan_rest", "end_run")
_ALLOWED = {"order": ("choose", "refused", "verified"), "execute": ("verified",), "continue": ("waiting",),
            "stop": ("executing", "waiting"), "feedback": ("rate",),
            "new_run": ("done", "rate", "refused", "verified", "choose", "error", "stopped"),
            "come_back": ("stopped",), "plan_rest": ("stopped",), "end_run": ("stopped", "verified")}
_DOING = {"order": "planning an order", "execute": "executing", "feedback": "storing the feedback",
          "new_run": "starting a new run", "come_back": "bringing the arm back to rest",
          "plan_rest": "planning the rest of the order", "end_run": "ending the run"}


class StationShutdown(BaseException):
    """Raised in the cell thread at its next progress step once the station is shutting down
    (a BaseException, as KeyboardInterrupt is: no ``except Exception`` on the way holds it up)."""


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
    bag: SceneBag | None = None  # the scene's picture from this recording, not the simulator's camera
    realtime_rate: float = 1.0  # how fast execution plays: 1 as the cell would move, 0 as fast as it can


class Control:
    """Which browser drives the cell: the first to take control, until it releases it or
    goes away; the others watch. Tokens are compared in constant time."""

    def __init__(self, timeout: float = DRIVER_TIMEOUT_S):
        self.timeout = timeout
        self._token, self._seen = None, 0.0
        self._lock = threading.Lock()

    def _is_driver(self, token) -> bool:
        return token is not None and self._token is not None and hmac.compare_digest(token, self._token)

    def seen(self, token) -> None:
        with self._lock:
            if self._is_driver(token):
                self._seen = time.monotonic()

    def alive(self) -> bool:
        with self._lock:
            return self._token is not None and time.monotonic() - self._seen < self.timeout

    def take(self, token) -> bool:
        with self._lock:
            free = self._token is None or time.monotonic() - self._seen >= self.timeout
            if token is not None and (free or self._is_driver(token)):
                self._token, self._seen = token, time.monotonic()
                return True
            return False

    def release(self, token) -> bool:
        """Release control if ``token`` holds it; whether it did."""
        with self._lock:
            if self._is_driver(token):
                self._token = None
                return True
            return False

    def drives(self, token) -> bool:
        with self._lock:
            return self._is_driver(token) and time.monotonic() - self._seen < self.timeout

    def held(self) -> bool:
        return self.alive()


class StationSession:
    """The session's state and its cell thread."""

    def __init__(self, options: StationOptions):
        limit_allocator_arenas()  # before the station's threads are made: a shift's runs stay level
        self.options = options
        self.out = Path(options.out)
        self.control = Control()
        self._lock = threading.Lock()
        self._state: dict[str, Any] = {"stage": "starting", "message": "starting the cell ...", "log": [], "progress": None,
                       "earlier": [], "run": None, "scene": None, "orders": [], "refusal": None, "plan": None,
                       "execution": None, "feedback": None, "meshcat_url": None, "error": None, "notice": None,
                       "chosen": None, "realtime_rate": options.realtime_rate}
        self._commands: queue.Queue = queue.Queue()
        self._go_ahead: queue.Queue = queue.Queue()
        self._busy: str | None = None  # the queued command the cell thread has not finished
        self._halt = threading.Event()
        self._shutting_down = threading.Event()
        self.halt_reason: str | None = None  # why the cell was halted mid-motion
        self.ended: str | None = None  # what the shutdown left: a line for the terminal
        self._model: LearnedModel | None = None
        self._demos: dict[int, Demo] = {}
        self._folder: OwnedFolder | None = None  # the run folder, lfd's while the station runs
        # Each run's picture in a child process: the camera's cell would stay in this one.
        self._camera = CameraProcess()
        self._thread = threading.Thread(target=self._cell, name="cell", daemon=True)

    # -- what the web server uses ---------------------------------------------------------
    def start(self) -> None:
        self._thread.start()

    def state(self) -> dict:
        with self._lock:
            return json.loads(json.dumps(self._state))

    def command(self, name: str, arguments: dict | None = None) -> str | None:
        """Hand the cell a command (its arguments checked by :mod:`lfd.station.commands`);
        the reason it cannot take it now, or None. Taking it is one step under the lock:
        a second command before the cell thread is done with the first is refused."""
        arguments = dict(arguments or {})
        if name not in _ALLOWED:
            return f"{name}: not a command of the station"
        if name == "feedback":
            refused = _feedback_refused(arguments)
            if refused is not None:
                return refused
        with self._lock:
            stage: str = self._state["stage"]
            if name in _QUEUED and self._busy is not None:
                return f"{name}: not now (the station is already {_DOING[self._busy]})"
            if stage not in _ALLOWED[name]:
                return f"{name}: not now (the station is {stage.replace('_', ' ')})"
            if name == "stop":
                self.halt_reason = "Stop pressed"
                self._halt.set()
                self._go_ahead.put("stop")
            elif name == "continue":
                self._state["stage"] = "executing"  # a second Continue finds it so and is refused
                self._go_ahead.put("continue")
            else:
                self._busy = name
                if name == "new_run":  # what the page shows until the run begins: not the last one's end
                    self._state.update(stage="perceiving", error=None, refusal=None, progress=None)
                self._commands.put((name, arguments))
        return None

    def shutdown(self) -> str | None:
        """The server is going away: halt the cell, stop a long stage at its next step and
        record a run that executes as interrupted (one never executed as declined); a
        line saying what was kept, if anything."""
        self.halt_reason = "the station was shut down"
        self._shutting_down.set()
        self._halt.set()
        self._go_ahead.put("shutdown")
        self._commands.put(("shutdown", {}))
        self._thread.join(timeout=_SHUTDOWN_WAIT_S)
        return self.ended

    # -- what the page shows: set by the cell thread and its run --------------------------
    def set_state(self, **changes) -> None:
        """Change what the page shows (keys of :meth:`state`: stage, scene, orders, plan, ...)."""
        with self._lock:
            self._state.update(changes)

    def update_execution(self, **changes) -> None:
        """Change keys of the page's ``execution`` (done, current, simulated_s, timeline, ...)."""
        with self._lock:
            self._state["execution"] = dict(self._state["execution"] or {}, **changes)

    def say(self, text: str) -> None:
        """The page's message, and a line of its log."""
        with self._lock:
            self._state["message"] = text
            log: list[str] = self._state["log"]
            self._state["log"] = (log + [text])[-_LOG_LINES:]

    # -- the cell thread ----------------------------------------------------------------
    def _cell(self) -> None:
        try:
            meshcat = local_meshcat(show_stats_plot=False)  # the page shows the rate the simulation keeps
            self.set_state(meshcat_url=meshcat.web_url())
            with folder_in_use(self.out, what="run folder", purpose="used by lfd station") as folder, \
                    RobotDatabase(self.options.db) as db, self._camera:
                self._folder = folder
                self._prepare(db)
                try:
                    self._serve_commands(db, meshcat)
                finally:
                    # The runs' cells hold the meshcat from C++, and a meshcat must end in
                    # the thread that made it: they are freed here, and it as this returns.
                    gc.collect()
        except StationShutdown:
            if self.ended is None:
                self.ended = f"stopped while {self.state()['stage'].replace('_', ' ')}"
        except BaseException as err:  # the page shows what broke; the terminal has the traceback
            traceback.print_exc()
            self.set_state(stage="error", error=f"{type(err).__name__}: {err}")

    def _serve_commands(self, db, meshcat) -> None:
        """One command at a time until the station shuts down; whatever one raises is shown."""
        run = self._guarded(lambda: self._next_run(db, meshcat, None), None)
        while True:
            try:
                name, arguments = self._commands.get(timeout=_IDLE_LOOK_S)
            except queue.Empty:
                if run is not None:
                    run.keep_view_fresh()
                continue
            if name == "shutdown":
                if run is not None:
                    run.shut_down("the station was shut down")
                return
            try:
                if name == "new_run" or run is None:
                    run = self._guarded(lambda: self._next_run(db, meshcat, run), run)
                else:
                    self._guarded(lambda: run.handle(name, arguments), run)
            finally:
                with self._lock:
                    self._busy = None
            if self._shutting_down.is_set():
                if run is not None:
                    run.shut_down("the station was shut down")
                return

    def _guarded(self, step, run):
        """``step()``'s result; on an exception, ``run`` after the page is told what broke
        (the run under way recorded as interrupted). A shutdown is let through."""
        try:
            return step()
        except StationShutdown:
            if run is not None:
                run.shut_down("the station was shut down")
            raise
        except UserError as err:
            self.set_state(stage="error", error=str(err), progress=None)
            self.say(f"refused: {err}")
        except Exception as err:  # a bug: the terminal has the traceback, the station stays usable
            traceback.print_exc()
            reason = f"{type(err).__name__}: {err}"
            if run is not None:
                self._guarded_interrupt(run, reason)
            self.set_state(stage="error", error=f"{reason} (a fault in lfd; the terminal shows where): press New run "
                                           f"to start afresh", progress=None)
            self.say(f"failed: {reason}")
        return run

    @staticmethod
    def _guarded_interrupt(run, reason: str) -> None:
        try:
            run.interrupted(f"a fault in lfd ({reason})")
        except Exception:  # recording the fault must not hide it
            traceback.print_exc()

    def _next_run(self, db, meshcat, previous):
        """A run begun on the changed scene, after ``previous`` is closed and the model checked."""
        if previous is not None:
            previous.close_unexecuted()
            previous.let_go_of_the_cell()
        self.tidy_memory()
        model, demos = self._current_model(db)
        run = StationRun(self, db, model, originals_from_demos(demos.values()), meshcat, picture=self._camera.picture)
        run.begin()
        return run

    def _prepare(self, db) -> None:
        """Earlier runs reported, the demos recorded (Ctrl-C keeps the finished ones)."""
        earlier = close_unfinished(db)
        runs = db.runs()
        if runs and runs[-1]["stage"] == "interrupted" and not earlier:
            last = runs[-1]
            by = last["summary"].get("interrupted_by", "an interruption")
            earlier.append(f"run {last['id']} was interrupted ({by}) after "
                           f"{', '.join(last['executed']) or 'nothing'}; not rated. This run starts the scene afresh.")
        self.set_state(earlier=earlier)
        self.set_state(stage="recording")
        try:
            ensure_demos(db, self.options.demos, scenario_path=self.options.demo_scenario, seed=self.options.seed,
                         workers=self.options.workers, say=self.say,
                         progress=lambda done, total: self.show_progress("recording demos", done, total),
                         cancel=self._shutting_down)
        except (RecordingCancelled, StationShutdown):
            have = len(db.demos())
            self.ended = (f"stopped while recording demos: {db.path} holds {have} of the {self.options.demos} "
                          f"demos asked for (every finished demo is kept; the next start records the rest)")
            raise StationShutdown from None

    def _current_model(self, db):
        """(model, demos by id): the model in use, or, when it is stale or the enabled demos
        changed, the newest that fits them or one learned now (the page says which)."""
        enabled = sorted(d.id for d in db.demos())
        newest = newest_model(db)
        current = self._model
        if (current is not None and newest is not None and newest.model_id == current.model_id
                and newest.stale is None and sorted(current.demo_ids) == enabled):
            return current, self._demos
        self.set_state(stage="learning", progress=None)
        demos = {d.id: db.demo(d.id) for d in db.demos()}
        model = ensure_model(db, demos, seed=self.options.seed, out=self.out, say=self.say, progress=self.show_progress)
        if self._folder is not None and (self.out / "learning.html").is_file():
            self._folder.record_file("learning.html")  # the report ensure_model wrote is lfd's
        self.set_state(progress=None)
        if current is not None and model.model_id != current.model_id:
            self.set_state(notice=f"{_why_changed(current, newest, enabled)}: this run uses model {model.model_id}, "
                             f"learned from the {len(demos)} enabled demos")
        self._model, self._demos = model, demos
        return model, demos

    def show_progress(self, label: str, done: int, total: int) -> None:
        """A long stage's progress bar on the page; where a shutdown stops that stage."""
        if self._shutting_down.is_set():
            raise StationShutdown
        self.set_state(progress={"label": label, "done": done, "total": total})

    # -- what a run uses while it executes ------------------------------------------------
    def halting(self) -> bool:
        return self._halt.is_set()

    def wait_for_go_ahead(self) -> str:
        """The collaborator's answer after a subtask: "continue", "stop", or "gone" when the
        driving browser went away (its tab closed) while the cell waited.

        The browser gets a whole driver timeout from the moment the cell waits: while a
        subtask ran, the simulation may have kept the server from answering its polls,
        and a browser that is still there must not be taken for gone."""
        waiting_since = time.monotonic()
        while True:
            try:
                return self._go_ahead.get(timeout=0.2)
            except queue.Empty:
                if not self.control.alive() and time.monotonic() - waiting_since >= self.control.timeout:
                    return "gone"

    def tidy_memory(self) -> None:
        """A run's cells freed now, in the cell thread that made them (a meshcat must end
        there), and the allocator's free pages handed back (:mod:`lfd.process_memory`)."""
        gc.collect()
        give_back_free_memory()

    def fresh_run(self) -> None:
        """Before a run executes: no stop left over, no answer left over."""
        self._halt.clear()
        self.halt_reason = None
        while not self._go_ahead.empty():
            self._go_ahead.get_nowait()


def _why_changed(current, newest, enabled: list) -> str:
    """Why the model in use gives way to another at a new run."""
    if newest is not None and newest.model_id == current.model_id and newest.stale:
        return f"model {current.model_id} is stale ({newest.stale})"
    if sorted(current.demo_ids) != enabled:
        return f"the enabled demos changed since model {current.model_id} was learned"
    if newest is None:
        return f"model {current.model_id} is no longer in the database"
    return f"model {newest.model_id} was stored after model {current.model_id}"


def _feedback_refused(arguments: dict) -> str | None:
    """Why a feedback command cannot be stored as given, or None."""
    if not isinstance(arguments.get("positive"), bool):
        return "feedback: say positive (true) or negative (false)"
    try:
        check_comment(arguments.get("comment", ""))
    except SequenceError as err:
        return f"feedback: {err}"
    return None
