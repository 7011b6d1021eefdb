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

Steps 3-7 are the online phase (:class:`lfd.online.OnlinePhase`); this module adds the
collaborator's prompts. Every stored step is one database transaction and every file is
written whole (:func:`workcell.files.write_owned`); the run's own record
(:mod:`lfd.run_record`) says how far it got, so a run stopped anywhere (Ctrl-C, a crash)
is found and reported by the next one, which then starts the scene afresh: the
simulated cell holds no state between runs.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

from lfd.online import StageClock
from workcell.camera import DEFAULT_FRAMES
from workcell.scenario import CHANGED_SCENARIO

__all__ = ["RunOptions", "Collaborator", "collaborative_run", "DEFAULT_WORKING_SCENARIO"]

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

    @property
    def working_scenario(self):
        return self.scenario or DEFAULT_WORKING_SCENARIO


class Collaborator:
    """The person at the cell: reads answers from ``stdin``; with ``assume_yes`` every
    question takes its automatic answer (the learned order, go on, feedback from the
    measured result)."""

    def __init__(self, assume_yes: bool = False, stdin=None, stdout=None):
        self.assume_yes = assume_yes
        self.stdin = stdin or sys.stdin
        self.stdout = stdout or sys.stdout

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


def collaborative_run(options: RunOptions, collaborator: Collaborator) -> int:
    """The whole session; returns the exit status (0: executed, every part at its goal)."""
    from lfd.database import RobotDatabase
    from lfd.run_record import RUN_FILES, RunRecord, close_unfinished
    from lfd.sequences import check_order, parse_order

    from lfd.background import BackgroundWriter

    from verify.plan_files import PLAN_FILES
    from workcell.files import folder_in_use, precheck

    out = Path(options.out)
    precheck(out, what="run folder", expect=RUN_FILES)  # a folder of the user's is refused before the work
    precheck(out / "plan", what="plan folder", expect=PLAN_FILES)
    clock = StageClock()
    with folder_in_use(out, what="run folder", purpose="used by lfd run") as folder, \
            RobotDatabase(options.db) as db, BackgroundWriter() as background:
        collaborator.say(f"{clock.elapsed()} robot database {db.path}: {db.count('demos')} demos, "
                         f"{db.count('models')} models, {db.count('feedback')} ratings, {db.count('runs')} runs")
        for line in close_unfinished(db):
            collaborator.say(f"  {line}")
        demos = _demos(db, options, collaborator, clock)
        model = _model(db, demos, options, collaborator, clock, out, background)
        if options.sequence is not None:  # a bad order is the user's input error, not an interrupted run
            check_order(model.task, parse_order(model.task, options.sequence))
        record = RunRecord.start(db, str(options.working_scenario), str(out), model.model_id)
        try:
            with _Interrupts() as interrupts:
                clock.check = interrupts.check
                status = _online(db, record, model, demos, options, collaborator, clock, out)
            for what, result in background.wait():
                if isinstance(result, Path) and result.name in RUN_FILES and result.parent == out:
                    folder.record_file(result.name)  # the learning report the worker wrote is lfd's
                collaborator.say(f"  {what}: " + (f"not written ({type(result).__name__}: {result}); "
                                                 f"`lfd learn --report FILE` writes it again"
                                                 if isinstance(result, Exception) else "written"))
            return status
        except BaseException as err:
            stage = record.interrupted(type(err).__name__)
            if stage is not None:
                collaborator.say(f"\nrun {record.id} interrupted while {stage} ({type(err).__name__}); what it "
                                 f"stored is whole; the next run goes on from the demos and the model")
            raise


def _demos(db, options: RunOptions, collaborator: Collaborator, clock: StageClock) -> dict:
    from tqdm import tqdm

    from lfd.offline import ensure_demos

    bar = None

    def progress(done, total):
        nonlocal bar
        bar = bar or tqdm(total=total, desc="recording demos", unit="demo", file=sys.stderr)
        bar.update(done - bar.n)

    try:
        return ensure_demos(db, options.demos, options.demo_scenario, options.seed, options.workers,
                            collaborator.say, progress, clock)
    finally:
        if bar is not None:
            bar.close()


def _model(db, demos: dict, options: RunOptions, collaborator: Collaborator, clock: StageClock, out: Path,
           background):
    from lfd.offline import ensure_model

    return ensure_model(db, demos, options.seed, out, collaborator.say, clock, background=background)


def _describe(model, order: list) -> str:
    return ", ".join(f"{key} ({model.task.subtask(key).pick})" for key in order)


def _choose_order(phase, library, model, options: RunOptions, collaborator: Collaborator):
    """The SequenceInfo the collaborator chose: a number from the orders on offer, or
    another order typed (checked against the task's dependencies)."""
    from lfd.sequences import SequenceError

    if options.sequence is not None:
        return phase.choose(library, options.sequence)
    offered = phase.offered(library)
    collaborator.say("orders on offer:")
    for k, info in enumerate(offered, start=1):
        rating = "learned, not rated" if not info.feedback else "rated positive"
        collaborator.say(f"  {k}. {_describe(model, info.order)}  [{rating}]")
    learned = next((k for k, info in enumerate(offered, start=1) if info.order == model.task.order), 1)
    while True:
        answer = collaborator.ask(f"which order? a number, or another order as subtask keys or part names "
                                  f"(Enter: {learned})", str(learned))
        if answer == "":
            return offered[learned - 1]
        if answer.isdigit():
            if 1 <= int(answer) <= len(offered):
                return offered[int(answer) - 1]
            collaborator.say(f"  {answer}: choose 1 to {len(offered)}")
            continue
        try:
            return phase.choose(library, answer)
        except SequenceError as err:
            collaborator.say(f"  {err}")
            if collaborator.assume_yes:
                raise


def _online(db, record, model, demos, options: RunOptions, collaborator: Collaborator, clock: StageClock,
            out: Path) -> int:
    """Steps 3-7 with the collaborator: perceive, choose, plan, confirm, execute, rate."""
    from lfd.identification import originals_from_demos
    from lfd.online import OnlinePhase, RefusedError, verdict_lines, verification_refusal
    from lfd.sequences import SequenceLibrary
    from workcell import load_scenario

    scenario = load_scenario(options.working_scenario)
    phase = OnlinePhase(scenario, originals_from_demos(demos.values()), model, options.frames, clock)
    scene = phase.perceive()
    _say_scene(collaborator, clock, scenario, scene)
    library = SequenceLibrary(db, model.task)
    chosen = _choose_order(phase, library, model, options, collaborator)
    record.chose(chosen.id)
    summary = {"run_id": record.id, "scenario": scenario.source, "model_id": model.model_id, "order": chosen.order,
               "sequence_id": chosen.id}
    collaborator.say(f"{clock.elapsed()} order {chosen.id}: {_describe(model, chosen.order)}; adapting, planning "
                     f"and verifying ...")
    try:
        plan = phase.plan(scene, chosen.order)
    except RefusedError as err:
        collaborator.say(f"{err.refusal.stage} refused the order: {err}")
        return _refused(record, err.refusal, summary, out, collaborator, clock)
    folder = out / "plan"
    write_plan = _plan_writer(phase, plan, folder, clock)
    write_plan()
    collaborator.say("\n".join(verdict_lines(plan)))
    summary["verification"] = {s.key: {"passed": s.passed, "min_clearance_m": None if s.verdict is None
                                       else s.verdict.min_clearance_m,
                                       "closest": None if s.verdict is None else
                                       [s.verdict.closest.robot_body, s.verdict.closest.other_body]}
                               for s in plan.subtasks}
    summary["plan"] = "plan"  # relative to the run's folder
    refusal = verification_refusal(plan)
    if refusal is not None:
        collaborator.say(f"{clock.elapsed()} verification refused the plan (see {folder / 'report.html'}): "
                         f"nothing runs")
        return _refused(record, refusal, summary, out, collaborator, clock)
    collaborator.say(f"{clock.elapsed()} verified. What the robot will do: {folder / 'preview.html'} "
                     f"(meshcat, offline); the checks: {folder / 'report.html'}")
    if not collaborator.confirm("execute the verified plan in the simulator?"):
        collaborator.say("not executed")
        _ask_feedback(phase, library, chosen, None, collaborator, summary)
        summary.update(stage="declined", seconds=clock.seconds)
        return _finish(record, "declined", summary, out, collaborator, 0)
    record.executing()
    outcome = phase.execute(plan, after_subtask=_go_ahead(record, collaborator, clock))
    summary["execution"] = outcome.to_dict()
    write_plan(summary["execution"])  # what the simulator did, in the plan's report and verification.json
    for t, a, b in outcome.collisions[:5]:
        collaborator.say(f"  unintended contact at {t:.2f} s: {a} / {b}")
    if not outcome.complete:
        collaborator.say(f"stopped by the collaborator after {outcome.stopped_after}")
    _ask_feedback(phase, library, chosen, outcome, collaborator, summary)
    stage = "executed" if outcome.complete else "stopped"
    summary.update(stage=stage, seconds=clock.seconds)
    return _finish(record, stage, summary, out, collaborator, 0 if outcome.success else 1)


def _plan_writer(phase, plan, folder: Path, clock: StageClock):
    """A function that writes the plan's folder (and, given it, what the simulator did)."""
    from lfd.online import plan_context
    from verify.plan_files import write_plan_folder

    context = plan_context(phase, plan.order, folder, {"learning report": "../learning.html",
                                                       "the run's record": "../run.json"})

    figures = {}  # the report's figures of this plan, drawn once for both writes

    def write(execution=None):
        with clock.stage("reports"):
            write_plan_folder(folder, plan, context, execution=execution, figures=figures)

    return write


def _say_scene(collaborator: Collaborator, clock: StageClock, scenario, scene) -> None:
    collaborator.say(f"{clock.elapsed()} {scenario.source}: the camera finds "
                     f"{', '.join(scene.parts) or 'no parts'}; {len(scene.obstacles)} obstacle(s)"
                     + (f"; missing: {', '.join(scene.missing)}" if scene.missing else ""))
    for obstacle in scene.obstacles:
        collaborator.say(f"  obstacle at ({obstacle.position[0]:.3f}, {obstacle.position[1]:.3f}) m, "
                         f"{' x '.join(f'{1000 * v:.0f}' for v in obstacle.size)} mm")


def _go_ahead(record, collaborator: Collaborator, clock: StageClock):
    """The callback after each executed subtask: the part's placement, and the
    collaborator's go-ahead (Enter means no)."""
    from lfd.online import execution_line

    def between(done, remaining) -> bool:
        clock.check()
        collaborator.say(execution_line(done))
        record.executed(done.key)
        if not remaining:
            return True
        if not done.fastened:
            collaborator.say(f"  the human could not fasten {done.part}")
        return collaborator.confirm(f"  {done.part} {'fastened' if done.fastened else 'left as it lies'}: "
                                    f"may the robot go on with {remaining[0]}?", automatic=True)

    return between


def _refused(record, refusal, summary: dict, out: Path, collaborator: Collaborator, clock: StageClock) -> int:
    summary.update(stage="refused", reason=refusal.reason, refusal=refusal.to_dict(), seconds=clock.seconds)
    return _finish(record, "refused", summary, out, collaborator, 1)


def _ask_feedback(phase, library, chosen, outcome, collaborator: Collaborator, summary: dict) -> None:
    """The collaborator's rating of the order, stored with the sequence."""
    from lfd.sequences import SequenceError, check_comment

    if outcome is None:
        automatic, comment = "s", ""
    elif outcome.success:
        automatic, comment = "p", "every part at its goal (automatic, --yes)"
    else:
        automatic, comment = "n", "not every part at its goal, or a contact (automatic, --yes)"
    while True:
        answer = collaborator.ask("your feedback on this order: p(ositive), n(egative) or Enter to skip?",
                                  automatic).lower()
        if answer in ("", "s", "skip"):
            summary["feedback"] = None
            return
        if answer[:1] in ("p", "n"):
            break
        collaborator.say("  please answer p, n or Enter")
    positive = answer[0] == "p"
    while not collaborator.assume_yes:
        comment = collaborator.ask("a comment (Enter: none)?", "")
        try:
            check_comment(comment)
            break
        except SequenceError as err:
            collaborator.say(f"  {err}")
    phase.rate(library, chosen.id, positive, comment)
    summary["feedback"] = {"positive": positive, "comment": comment}
    collaborator.say(f"stored {'positive' if positive else 'negative'} feedback on order {chosen.id}"
                     + ("" if positive else ": it will not be offered again"))


def _finish(record, stage: str, summary: dict, out: Path, collaborator: Collaborator, status: int) -> int:
    from verify.plan_files import now
    from workcell.files import write_owned

    record.finish(stage, summary)
    path = write_owned(out, "run.json", json.dumps({"format": "lfd-run 2", "created": now(), **summary}, indent=2)
                       + "\n", what="run folder")
    collaborator.say("")
    collaborator.say(f"run {record.id}: {stage}")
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
    collaborator.say(f"  reports: {plan}{path}")
    return status
