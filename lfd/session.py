"""One run of the online phase with a collaborator: the run layer under every front end.

:class:`RunSession` owns a run's lifecycle, whichever front end drives it: the run's own
record in the robot database (:mod:`lfd.run_record`), the sequence library (the orders
on offer, the collaborator's choice, the feedback), the plan folder ``plan/`` written
once the order is verified and again once it ran, and ``run.json`` (format
``lfd-run 2``) when it ends. It also says what every front end says alike: the order
described with its parts, the stored feedback.

A front end holds only its dialogue with the collaborator. A dialogue that asks its
questions in turn implements :class:`Collaborator` and hands it to :func:`converse`,
which walks the paper's order: perceive, choose, plan, confirm, execute with the
go-ahead after each subtask, rate (``lfd run`` does so in the terminal,
:mod:`lfd.run`). A dialogue driven by events calls the session's steps itself, one
event at a time (the station in the browser, :mod:`lfd.station.run`).

A new front end: implement :class:`Collaborator` (five methods) and call
:func:`converse`, or call the steps of :class:`RunSession` as its events come.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TypeVar

from lfd.camera_process import take_picture
from lfd.online import (
    OnlinePhase,
    PerceivedScene,
    Refusal,
    RefusedError,
    StageClock,
    hidden_space_question,
    perceived_as_line,
    plan_context,
    seen_as_other_bodies,
    verdict_lines,
    verification_refusal,
)
from lfd.run_record import RUN_FILES, RunRecord
from lfd.sequences import SequenceLibrary
from verify.plan_files import PLAN_FILES, now, write_plan_folder
from workcell.files import precheck, write_owned

if TYPE_CHECKING:  # for annotations only: the run layer reaches verify and the outcomes through the phase
    from lfd.database import SequenceInfo
    from lfd.outcomes import ExecutionOutcome
    from lfd.rgbd_bags import SceneBag
    from workcell.camera import Frame
    from workcell.scenario import Scenario
    from verify.plan import ScenePlan
    from verify.plan_files import PlanContext

_T = TypeVar("_T")

__all__ = ["RunSession", "Collaborator", "Offer", "converse", "describe_order", "perceived_as_lines",
           "precheck_run_folder", "RUN_FORMAT", "PLAN_FOLDER"]

RUN_FORMAT = "lfd-run 2"  # run.json's format
PLAN_FOLDER = "plan"  # the run's plan folder, relative to the run's folder
# The other pages of the run, as the plan's pages link them (relative to the plan folder).
_PLAN_LINKS = {"learning report": "../learning.html", "the run's record": "../run.json"}


def precheck_run_folder(out) -> None:
    """Refuse, before any work, a run folder ``out`` whose files would replace one of the
    user's: the run's own files and its plan folder's (:func:`workcell.files.precheck`)."""
    out = Path(out)
    precheck(out, what="run folder", expect=RUN_FILES)
    precheck(out / PLAN_FOLDER, what="plan folder", expect=PLAN_FILES)


def describe_order(task, order: list) -> str:
    """``order`` (subtask keys) as a person reads it: each key with the part it moves."""
    return ", ".join(f"{key} ({task.subtask(key).pick})" for key in order)


def perceived_as_lines(scene: PerceivedScene) -> list[str]:
    """A line for each part of ``scene`` perceived as another body than its own name's."""
    return [perceived_as_line(part, body) for part, body in seen_as_other_bodies(scene).items()]


@dataclass(frozen=True)
class Offer:
    """An order on offer.

    Attributes
    ----------
    sequence : lfd.database.SequenceInfo
        The stored order (its id, source, subtask keys and feedback).
    described : str
        The order with the parts it moves (:func:`describe_order`).
    learned : bool
        Whether it is the demonstrated order.
    """

    sequence: object
    described: str
    learned: bool

    @property
    def latest(self):
        """The order's latest rating (lfd.database.FeedbackInfo), or None."""
        return self.sequence.feedback[-1] if self.sequence.feedback else None


class Collaborator(Protocol):
    """The person at the cell, as :func:`converse` asks them in turn."""

    def say(self, text: str = "") -> None:
        """Tell the collaborator ``text``."""

    def choose_order(self, offered: list, compose: Callable[[str], SequenceInfo]) -> SequenceInfo:
        """The SequenceInfo of the order to run: one of ``offered`` (:class:`Offer`), or
        ``compose(typed)`` of an order typed (subtask keys or part names; it raises
        lfd.sequences.SequenceError for an order the task does not allow)."""

    def confirm_execution(self, plan) -> bool:
        """Whether the verified ``plan`` (verify.plan.ScenePlan) may run."""

    def confirm_hidden_space(self, question: str) -> bool:
        """Whether the space the plan enters behind perceived tools, which the camera
        cannot see, is clear (``question`` says where: lfd.online.hidden_space_question)."""

    def go_ahead(self, done, remaining: list) -> bool:
        """After the subtask ``done`` (lfd.outcomes.SubtaskExecution): whether the robot
        may go on with ``remaining`` (subtask keys; empty after the last, when the answer
        is not asked for)."""

    def feedback(self, outcome) -> tuple | None:
        """(positive, comment) on the order, or None to skip; ``outcome`` is the
        ExecutionOutcome, or None when the plan was not executed."""


class RunSession:
    """A run's lifecycle: its record, its orders, its plan folder and its run.json.

    Parameters
    ----------
    db : lfd.database.RobotDatabase
    model : lfd.learning.LearnedModel
    out : Path
        The run's folder (lfd's): ``run.json`` and ``plan/`` are written there.
    scenario : str
        The working scene's file, as the run's record names it.
    clock : StageClock
    say : callable(str)
        Where the session's own lines go (the front end's log or terminal).

    Attributes
    ----------
    record : lfd.run_record.RunRecord
    library : lfd.sequences.SequenceLibrary
    phase : OnlinePhase or None
        From :meth:`perceive` on.
    scene, chosen, plan, outcome
        What the run has come to: PerceivedScene, SequenceInfo, verify.plan.ScenePlan,
        ExecutionOutcome (None until then).
    summary : dict
        What run.json and the run's record will hold.
    run_json : Path or None
        Once written.
    """

    def __init__(self, db, model, *, out: Path, scenario: str, clock: StageClock, say: Callable[[str], None]):
        self.db, self.model, self.out, self.clock, self.say = db, model, Path(out), clock, say
        self.record = RunRecord.start(db, scenario, str(out), model.model_id)
        self.library = SequenceLibrary(db, model.task)
        self.phase: OnlinePhase | None = None
        self.scene: PerceivedScene | None = None
        self.chosen: SequenceInfo | None = None
        self.plan: ScenePlan | None = None
        self.outcome: ExecutionOutcome | None = None
        self.summary: dict = {"run_id": self.record.id}
        self.run_json: Path | None = None
        self._context: PlanContext | None = None  # the plan's context, from plan_order() on
        self._carrying_on = False  # the plan is the rest of the order after a stop (plan_rest)
        self._way_back = None  # the arm's way back to rest after the stop (come_back), once taken
        self._figures: dict = {}  # the plan report's figures, drawn once for its writes before and after it ran

    @property
    def plan_folder(self) -> Path:
        return self.out / PLAN_FOLDER

    # -- the steps, in order ------------------------------------------------------------
    def perceive(self, scenario, originals: list, frames: int, bag: SceneBag | None = None, *,
                 picture: Callable[[Scenario, int], Frame] = take_picture) -> PerceivedScene:
        """The online phase in ``scenario`` (its objects identified against ``originals``)
        and the scene its camera sees, or the scene in ``bag`` (raises RefusedError;
        lfd.bag_files.BagError for a bag that holds no picture). ``picture`` takes the
        simulator camera's picture (:class:`lfd.online.OnlinePhase`)."""
        self.phase = OnlinePhase(scenario, originals, model=self.model, frames=frames, clock=self.clock, bag=bag,
                                 picture=picture)
        self.summary.update(scenario=scenario.source, model_id=self.model.model_id)
        self.scene = self.phase.perceive()
        return self.scene

    def describe(self, order: list) -> str:
        return describe_order(self.model.task, order)

    def offered(self) -> list:
        """The orders on offer (:class:`Offer`): those rated positive, then the learned one."""
        task = self.model.task
        return [Offer(info, self.describe(info.order), info.order == task.order)
                for info in _after(self.phase, 'perceive').offered(self.library)]

    def compose(self, order) -> SequenceInfo:
        """The SequenceInfo of an order typed or composed (stored; raises
        lfd.sequences.SequenceError when the task does not allow it)."""
        return _after(self.phase, 'perceive').choose(self.library, order)

    def choose(self, sequence) -> None:
        """``sequence`` (SequenceInfo) is the order this run plans."""
        self.chosen = sequence
        self.record.chose(sequence.id)
        self.summary.update(order=sequence.order, sequence_id=sequence.id)

    def plan_order(self, progress=None):
        """The chosen order adapted, planned and verified (verify.plan.ScenePlan, passed or
        not), its plan folder written and its verdicts in the summary; raises RefusedError
        when adaptation refuses. ``progress(label, done, total)`` as it goes."""
        phase = _after(self.phase, "perceive")
        self.plan = phase.plan(_after(self.scene, "perceive"), _after(self.chosen, "choose").order, progress=progress)
        self._context = plan_context(phase, self.plan.order, self.plan_folder, _PLAN_LINKS)
        self._write_plan()
        self.summary["verification"] = {
            s.key: {"passed": s.passed, "min_clearance_m": None if s.verdict is None else s.verdict.min_clearance_m,
                    "closest": None if s.verdict is None else [s.verdict.closest.robot_body,
                                                               s.verdict.closest.other_body]}
            for s in self.plan.subtasks}
        self.summary["plan"] = PLAN_FOLDER
        return self.plan

    def execute(self, go_ahead: Callable, **simulation):
        """The verified plan in the simulator (ExecutionOutcome): after each subtask the
        record notes it and ``go_ahead(done, remaining)`` says whether the robot goes on;
        ``simulation`` goes to :meth:`lfd.online.OnlinePhase.execute` (meshcat, halt,
        realtime_rate). The plan folder is written again with what the simulator did."""
        self.record.executing()

        def between(done, remaining) -> bool:
            self.clock.check()
            self.record.executed(done.key)
            return go_ahead(done, remaining)

        phase = _after(self.phase, "perceive")
        plan = _after(self.plan, "plan_order")
        outcome = phase.execute(plan, after_subtask=between, bodies=_after(self.scene, "perceive").bodies,
                                carry_on=self._carrying_on, **simulation)
        if self._carrying_on and self.outcome is not None:
            words = "planned again from where the stop left the cell: " + ", ".join(plan.order)
            if self._way_back is not None:
                words = f"{self._way_back.line()}; {words}"
            outcome = self.outcome.after_stop(outcome, way_back=self._way_back, words=words)
        self.outcome, self._carrying_on, self._way_back = outcome, False, None
        self.summary["execution"] = self.outcome.to_dict()
        self._write_plan(self.summary["execution"])  # in the plan's report and verification.json
        return self.outcome

    # -- after a stop -----------------------------------------------------------------
    @property
    def stopped(self):
        """The cell the last stop left (:class:`lfd.stopped_cell.StoppedCell`), or None."""
        return None if self.phase is None else self.phase.stopped

    def come_back(self, **simulation):
        """The arm the stop left during its subtask back to rest along the way it came
        (:class:`lfd.stopped_cell.WayBackOutcome`); ``simulation`` as for :meth:`execute`."""
        way = self._way_back = _after(self.phase, "perceive").come_back(**simulation)
        self.summary["way_back"] = {"kind": way.kind, "subtask": way.subtask, "part": way.part,
                                    "completed": way.completed, "line": way.line()}
        return way

    def plan_rest(self, progress=None):
        """The subtasks the stop left undone, in the chosen order, planned and verified
        again from the cell as it is now (verify.plan.ScenePlan): the parts fastened so
        far at their goals on the base, the others where the camera saw them (a part put
        back lies where it was taken); its plan folder written. Execute then goes on in
        the same cell. Raises RefusedError when adaptation refuses, when a placed part
        could not be fastened (the rest would be planned against a part nobody holds), or
        when a subtask not done was to set its part down for a regrasp (it may lie where
        no picture shows it)."""
        phase = _after(self.phase, "perceive")
        cell = self.stopped
        if cell is None or not cell.at_rest:
            raise RuntimeError("RunSession.plan_rest: the arms must be at rest after a stop (come_back first)")
        loose = [key for key in cell.done if self.model.task.subtask(key).pick not in cell.fastened]
        if loose:
            raise RefusedError(Refusal("adaptation", "part not clear",
                                       f"{', '.join(loose)} placed a part that could not be fastened: the rest "
                                       f"cannot be planned around it. End the run, clear the part, then New run"))
        if cell.regrasps_not_done:
            raise RefusedError(Refusal("adaptation", "part not clear",
                                       f"{', '.join(cell.regrasps_not_done)} was to set its part down on the table "
                                       f"and pick it up again: it may lie there now, where the picture taken before "
                                       f"the run does not show it. End the run, then New run (the camera looks again)"))
        self.plan = phase.plan(_after(self.scene, "perceive"), cell.not_done, progress=progress,
                               fastened=dict(cell.fastened))
        self._carrying_on = True
        self._context = plan_context(phase, self.plan.order, self.plan_folder, _PLAN_LINKS)
        self._write_plan()
        self.summary["rest_of_order"] = {
            "order": list(self.plan.order), "fastened_before": list(cell.fastened),
            "verification": {s.key: {"passed": s.passed} for s in self.plan.subtasks}}
        return self.plan

    def rate(self, feedback: tuple | None) -> None:
        """Store the collaborator's (positive, comment) on the chosen order; None: skipped."""
        if feedback is None:
            self.summary["feedback"] = None
            return
        positive, comment = feedback
        chosen = _after(self.chosen, "choose")
        if chosen.id is None:  # only a writable database gives a run, and it stores every order it offers
            raise RuntimeError(f"order {chosen.order} was never stored: it cannot be rated")
        _after(self.phase, "perceive").rate(self.library, chosen.id, positive, comment)
        self.summary["feedback"] = {"positive": positive, "comment": comment}
        self.say(f"stored {'positive' if positive else 'negative'} feedback on order {chosen.id}"
                 + ("" if positive else ": it will not be offered again"))

    # -- endings ------------------------------------------------------------------------
    def refused(self, refusal) -> Path:
        """The run ends refused (:class:`lfd.online.Refusal`); run.json's path."""
        return self.finish("refused", reason=refusal.reason, refusal=refusal.to_dict())

    def finish(self, stage: str, **extra) -> Path:
        """The run ends in ``stage`` (executed, stopped, declined, refused, interrupted):
        its record finished and run.json written; run.json's path."""
        self.summary.update(stage=stage, seconds=self.clock.seconds, **extra)
        self.record.finish(stage, self.summary)
        self.run_json = write_owned(self.out, "run.json",
                                    json.dumps({"format": RUN_FORMAT, "created": now(), **self.summary}, indent=2)
                                    + "\n", what="run folder")
        return self.run_json

    def _write_plan(self, execution: dict | None = None) -> None:
        with self.clock.stage("reports"):
            write_plan_folder(self.plan_folder, _after(self.plan, "plan_order"), _after(self._context, "plan_order"),
                              execution=execution, figures=self._figures)


def _after(value: _T | None, step: str) -> _T:
    """``value``, which the run's step ``step`` sets: a step called out of order is lfd's bug."""
    if value is None:
        raise RuntimeError(f"RunSession: {step}() must come first")
    return value


def converse(run: RunSession, collaborator: Collaborator, *, scenario, originals: list, frames: int,
             bag: SceneBag | None = None) -> int:
    """The online phase with a collaborator asked in turn: perceive ``scenario`` (or the
    scene in ``bag``), choose, plan, confirm, execute in ``scenario``'s simulator, rate;
    run.json written. The exit status: 0 executed with every part at its goal, or
    declined; 1 refused or not a success."""
    clock, say = run.clock, collaborator.say
    scene = run.perceive(scenario, originals, frames, bag=bag)
    say(f"{clock.elapsed()} {scenario.source}: the camera finds {', '.join(scene.parts) or 'no parts'}; "
        f"{len(scene.obstacles)} obstacle(s)" + (f"; missing: {', '.join(scene.missing)}" if scene.missing else ""))
    for obstacle in scene.obstacles:
        say(f"  obstacle at ({obstacle.position[0]:.3f}, {obstacle.position[1]:.3f}) m, "
            f"{' x '.join(f'{1000 * v:.0f}' for v in obstacle.size)} mm")
    for line in perceived_as_lines(scene):
        say(f"  {line}")
    for note in scene.detections.warnings:
        say(f"  perception: {note}")
    chosen = collaborator.choose_order(run.offered(), run.compose)
    run.choose(chosen)
    say(f"{clock.elapsed()} order {chosen.id}: {run.describe(chosen.order)}; adapting, planning and "
        f"verifying ...")
    try:
        plan = run.plan_order()
    except RefusedError as err:
        say(f"{err.refusal.stage} refused the order: {err}")
        run.refused(err.refusal)
        return 1
    folder = run.plan_folder
    say("\n".join(verdict_lines(plan)))
    refusal = verification_refusal(plan)
    if refusal is not None:
        say(f"{clock.elapsed()} verification refused the plan (see {folder / 'report.html'}): nothing runs")
        run.refused(refusal)
        return 1
    say(f"{clock.elapsed()} verified. What the robot will do: {folder / 'preview.html'} (meshcat, offline); the "
        f"checks: {folder / 'report.html'}")
    question = hidden_space_question(plan)
    if question is not None and not collaborator.confirm_hidden_space(question):
        say("not executed: the space behind the tool is not known to be clear; clear it, or move the tool so that "
            "the camera sees behind it, and run again")
        run.rate(collaborator.feedback(None))
        run.finish("declined")
        return 0
    if not collaborator.confirm_execution(plan):
        say("not executed")
        run.rate(collaborator.feedback(None))
        run.finish("declined")
        return 0
    outcome = run.execute(collaborator.go_ahead)
    for t, a, b in outcome.collisions[:5]:
        say(f"  unintended contact at {t:.2f} s: {a} / {b}")
    if not outcome.complete:
        say(f"stopped by the collaborator after {outcome.stopped_after}")
    run.rate(collaborator.feedback(outcome))
    run.finish("executed" if outcome.complete else "stopped")
    return 0 if outcome.success else 1
