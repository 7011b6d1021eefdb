"""``lfd run``: the collaborative assembly from nothing to a rated, executed task.

One session with the collaborator, in the paper's order:

1. demos: recorded on the demonstration scene when the database has fewer than asked
   (an interrupted recording keeps its whole demos and goes on from there);
2. learning: the newest model learned from exactly these demos, or a new one;
3. perception of the changed scene and identification of its objects;
4. the sequence: the learned and the positively rated orders are shown; the
   collaborator picks one or types another (``--sequence``; ``--yes`` takes the learned);
5. adaptation, planning and verification; the preview and the report are written;
6. the collaborator confirms; the simulator executes subtask by subtask, the human
   fastens each placed part and confirms before the robot goes on;
7. feedback on the order, stored for the next time; a summary and ``run.json``.

The run's folder (``--out``) is lfd's (:mod:`workcell.files`): made if missing, empty, or
one lfd made; it holds ``run.json``, ``learning.html`` and ``plan/`` (a plan folder of its
own), and lfd refuses at once, before any work, a run whose files would replace one of
the user's. It is locked while the run goes on: a second run into it is refused.

Steps 3-7 are one run of the online phase (:mod:`lfd.session`); this module adds the
collaborator's prompts. Every stored step is one database transaction and every file is
written whole (:func:`workcell.files.write_owned`); the run's own record
(:mod:`lfd.run_record`) says how far it got, so a run stopped anywhere (Ctrl-C, a crash)
is found and reported by the next one, which then starts the scene afresh: the
simulated cell holds no state between runs.
"""

from __future__ import annotations

import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from lfd.background import BackgroundWriter
from lfd.database import RobotDatabase
from lfd.identification import originals_from_demos
from lfd.offline import ensure_demos, ensure_model
from lfd.online import StageClock, execution_line
from lfd.run_record import RUN_FILES, close_unfinished
from lfd.sequences import SequenceError, check_comment, check_order, parse_order
from lfd.session import RunSession, converse, precheck_run_folder
from workcell import load_scenario
from workcell.camera import DEFAULT_FRAMES
from workcell.files import folder_in_use
from workcell.scenario import CHANGED_SCENARIO

if TYPE_CHECKING:
    from lfd.rgbd_bags import SceneBag

__all__ = ["RunOptions", "TerminalDialogue", "collaborative_run", "DEFAULT_WORKING_SCENARIO"]

# The files a run writes into its folder, beside its plan folder plan/.
# The changed scene of the default run: parts moved and turned, a tool left on the table.
DEFAULT_WORKING_SCENARIO = CHANGED_SCENARIO


@dataclass
class RunOptions:
    scenario: str | None = None  # the working scene (default: DEFAULT_WORKING_SCENARIO)
    demo_scenario: str | None = None  # the demonstration scene (default: the default scenario)
    db: str = "lfd.db"
    out: str = "out"
    seed: int = 0
    sequence: str | None = None
    yes: bool = False
    demos: int = 9
    workers: int = 0  # 0: up to two, as many as there are cores
    frames: int = DEFAULT_FRAMES
    bag: SceneBag | None = None  # the scene's picture from this recording, not the simulator's camera

    @property
    def working_scenario(self):
        return self.scenario or DEFAULT_WORKING_SCENARIO


class TerminalDialogue:
    """The person at the cell in the terminal (a :class:`lfd.session.Collaborator`):
    reads answers from ``stdin``; with ``assume_yes`` every question takes its automatic
    answer (the learned order, go on, feedback from the measured result). ``sequence``,
    an order given on the command line, is taken without asking."""

    def __init__(self, assume_yes: bool = False, stdin=None, stdout=None, sequence: str | None = None):
        self.assume_yes = assume_yes
        self.stdin = stdin or sys.stdin
        self.stdout = stdout or sys.stdout
        self.sequence = sequence

    def say(self, text: str = "") -> None:
        print(text, file=self.stdout, flush=True)

    def ask(self, question: str, automatic: str) -> str:
        """The answer to ``question`` (stripped); ``automatic`` under ``--yes``."""
        if self.assume_yes:
            self.say(f"{question} {automatic}  (--yes)")
            return automatic
        print(question + " ", end="", file=self.stdout, flush=True)
        line = self.stdin.readline()
        if not line:
            raise EOFError("no answer: the input ended; answer the questions, or run with --yes")
        return line.strip()

    def confirm(self, question: str, automatic: bool = True) -> bool:
        """A yes/no question; Enter means no (nothing runs without a yes)."""
        while True:
            answer = self.ask(f"{question} [y/n]", "y" if automatic else "n").lower()
            if answer in ("y", "yes"):
                return True
            if answer in ("n", "no", ""):
                return False
            self.say("  please answer y or n")

    # -- lfd.session.Collaborator -------------------------------------------------------
    def choose_order(self, offered: list, compose):
        """A number from the orders on offer, or another order typed (checked against the
        task's dependencies; a refused one is asked again)."""
        if self.sequence is not None:
            return compose(self.sequence)
        self.say("orders on offer:")
        for k, offer in enumerate(offered, start=1):
            rating = "learned, not rated" if not offer.sequence.feedback else "rated positive"
            self.say(f"  {k}. {offer.described}  [{rating}]")
        learned = next((k for k, offer in enumerate(offered, start=1) if offer.learned), 1)
        while True:
            answer = self.ask(f"which order? a number, or another order as subtask keys or part names "
                              f"(Enter: {learned})", str(learned))
            if answer == "":
                return offered[learned - 1].sequence
            if answer.isdigit():
                if 1 <= int(answer) <= len(offered):
                    return offered[int(answer) - 1].sequence
                self.say(f"  {answer}: choose 1 to {len(offered)}")
                continue
            try:
                return compose(answer)
            except SequenceError as err:
                self.say(f"  {err}")
                if self.assume_yes:
                    raise

    def confirm_execution(self, plan) -> bool:
        return self.confirm("execute the verified plan in the simulator?")

    def confirm_hidden_space(self, question: str) -> bool:
        return self.confirm(question)

    def go_ahead(self, done, remaining: list) -> bool:
        """The part's placement, and the go-ahead for the next subtask (Enter means no)."""
        self.say(execution_line(done))
        if not remaining:
            return True
        if not done.fastened:
            self.say(f"  the human could not fasten {done.part}")
        return self.confirm(f"  {done.part} {'fastened' if done.fastened else 'left as it lies'}: "
                            f"may the robot go on with {remaining[0]}?", automatic=True)

    def feedback(self, outcome) -> tuple | None:
        """p(ositive) or n(egative) and a comment, or Enter to skip; under ``--yes`` from
        the measured result."""
        if outcome is None:
            automatic, comment = "s", ""
        elif outcome.success:
            automatic, comment = "p", "every part at its goal (automatic, --yes)"
        else:
            automatic, comment = "n", "not every part at its goal, or a contact (automatic, --yes)"
        while True:
            answer = self.ask("your feedback on this order: p(ositive), n(egative) or Enter to skip?",
                              automatic).lower()
            if answer in ("", "s", "skip"):
                return None
            if answer[:1] in ("p", "n"):
                break
            self.say("  please answer p, n or Enter")
        while not self.assume_yes:
            comment = self.ask("a comment (Enter: none)?", "")
            try:
                check_comment(comment)
                break
            except SequenceError as err:
                self.say(f"  {err}")
        return answer[0] == "p", comment


class _Interrupts:
    """Ctrl-C during a run: raised at once and, should a callback from Drake's C++ code
    have swallowed it (Python drops an exception raised while it runs a destructor or a
    callback it cannot propagate), again at the next stage boundary."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self) -> "_Interrupts":
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def _handle(self, signum, frame):
        self.requested = True
        raise KeyboardInterrupt

    def check(self) -> None:
        if self.requested:
            raise KeyboardInterrupt


def collaborative_run(options: RunOptions, collaborator: TerminalDialogue) -> int:
    """The whole session; returns the exit status (0: executed, every part at its goal)."""
    out = Path(options.out)
    precheck_run_folder(out)  # a folder of the user's is refused before the work
    clock = StageClock()
    with folder_in_use(out, what="run folder", purpose="used by lfd run") as folder, \
            RobotDatabase(options.db) as db, BackgroundWriter() as background:
        collaborator.say(f"{clock.elapsed()} robot database {db.path}: {db.count('demos')} demos, "
                         f"{db.count('models')} models, {db.count('feedback')} ratings, {db.count('runs')} runs")
        for line in close_unfinished(db):
            collaborator.say(f"  {line}")
        demos = _demos(db, options, collaborator, clock)
        model = _model(db, demos, options=options, collaborator=collaborator, clock=clock, out=out,
                       background=background)
        if options.sequence is not None:  # a bad order is the user's input error, not an interrupted run
            check_order(model.task, parse_order(model.task, options.sequence))
        run = RunSession(db, model, out=out, scenario=str(options.working_scenario), clock=clock,
                         say=collaborator.say)
        try:
            with _Interrupts() as interrupts:
                clock.check = interrupts.check
                status = _online(run, demos, options, collaborator)
            for what, result in background.wait():
                if isinstance(result, Path) and result.name in RUN_FILES and result.parent == out:
                    folder.record_file(result.name)  # the learning report the worker wrote is lfd's
                collaborator.say(f"  {what}: " + (f"not written ({type(result).__name__}: {result}); "
                                                 f"`lfd learn --report FILE` writes it again"
                                                 if isinstance(result, Exception) else "written"))
            return status
        except BaseException as err:
            stage = run.record.interrupted(type(err).__name__)
            if stage is not None:
                collaborator.say(f"\nrun {run.record.id} interrupted while {stage} ({type(err).__name__}); what it "
                                 f"stored is whole; the next run goes on from the demos and the model")
            raise


def _demos(db, options: RunOptions, collaborator: TerminalDialogue, clock: StageClock) -> dict:
    bar = None

    def progress(done, total):
        nonlocal bar
        bar = bar or tqdm(total=total, desc="recording demos", unit="demo", file=sys.stderr)
        bar.update(done - bar.n)

    try:
        return ensure_demos(db, options.demos, scenario_path=options.demo_scenario, seed=options.seed,
                            workers=options.workers, say=collaborator.say, progress=progress, clock=clock)
    finally:
        if bar is not None:
            bar.close()


def _model(db, demos: dict, *, options: RunOptions, collaborator: TerminalDialogue, clock: StageClock, out: Path,
           background):
    return ensure_model(db, demos, seed=options.seed, out=out, say=collaborator.say, clock=clock, background=background)


def _online(run, demos: dict, options: RunOptions, collaborator: TerminalDialogue) -> int:
    """Steps 3-7 with the collaborator (:func:`lfd.session.converse`), then the run's summary."""
    scenario = load_scenario(options.working_scenario)
    status = converse(run, collaborator, scenario=scenario, originals=originals_from_demos(demos.values()),
                      frames=options.frames, bag=options.bag)
    _say_summary(run, collaborator)
    return status


def _say_summary(run, collaborator: TerminalDialogue) -> None:
    """How the run ended: the placements, the verdicts, the times and where its files are."""
    summary, out = run.summary, run.out
    collaborator.say("")
    collaborator.say(f"run {run.record.id}: {summary['stage']}")
    execution = summary.get("execution")
    if execution:
        for part, p in execution["placement"].items():
            collaborator.say(f"  {part:<16} {p['demonstrated_mm']:5.2f} mm {p['demonstrated_deg']:5.2f} deg from the "
                             f"demonstrated placement{'' if p['fastened'] else ' (not fastened)'}")
        collaborator.say(f"  {'success' if execution['success'] else 'NOT a success'}: "
                         f"{len(execution['collisions'])} unintended contacts, "
                         f"{len(execution['disturbed'])} parts pushed; simulated {execution['simulated_s']:.1f} s")
    for key, v in summary.get("verification", {}).items():
        clearance = v["min_clearance_m"]
        collaborator.say(f"  {key:<8} verification {'passed' if v['passed'] else 'FAILED'}, clearance to the world "
                         + ("-" if clearance is None else f"{1000 * clearance:.1f} mm ({' / '.join(v['closest'])})"))
    collaborator.say("  times: " + ", ".join(f"{k} {v:.1f} s" for k, v in summary.get("seconds", {}).items()))
    plan = f"{out / summary['plan']}/ (report.html, preview.html, verification.json), " if "plan" in summary else ""
    collaborator.say(f"  reports: {plan}{run.run_json}")
