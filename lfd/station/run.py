"""One run at the station: the browser's dialogue over one run of the online phase
(:class:`lfd.session.RunSession`: the scene perceived, an order chosen, planned and
verified, executed with the collaborator's go-ahead, rated). Its steps run in the
station's cell thread, one browser command each; between subtasks it waits for the
browser's answer."""

from __future__ import annotations

import numpy as np

from lfd.camera_process import take_picture
from lfd.cell_view import OBSTACLE_RGBA, CellView, obstacle_names, shown_colours
from lfd.execution_watch import PartPlace
from lfd.online import (
    RefusedError,
    StageClock,
    execution_line,
    hidden_space_question,
    missing_parts_refusal,
    verification_refusal,
)
from lfd.sequences import SequenceError
from lfd.session import RunSession, perceived_as_lines
from lfd.station.live import LiveExecution
from lfd.station.stop_summary import stop_summary
from workcell import load_scenario
from workcell.scenario import CHANGED_SCENARIO

__all__ = ["StationRun"]

# Why the robot stopped, by the answer the cell thread got while it waited between subtasks.
_STOPPED_BY = {"stop": "Stop pressed", "gone": "the driving browser went away", "shutdown": "the station was shut down"}


class StationRun:
    """A run of the online phase driven from the browser.

    Parameters
    ----------
    session : lfd.station.session.StationSession
        The page's state (:meth:`~lfd.station.session.StationSession.set_state`, ``say``)
        and the browser's answers.
    db : lfd.database.RobotDatabase
    model : lfd.learning.LearnedModel
    originals : list of SceneObject
        The demos' objects, to identify the perceived ones against.
    meshcat : pydrake.geometry.Meshcat
        The live 3-D view.
    picture : callable, optional
        ``picture(scenario, frames)`` takes the simulator camera's picture
        (:class:`lfd.online.OnlinePhase`); the station's takes it in a child process
        (:class:`lfd.camera_process.CameraProcess`).
    """

    def __init__(self, session, db, model, originals: list, meshcat, *, picture=take_picture):
        self.session, self.db, self.model, self.originals, self.meshcat = session, db, model, originals, meshcat
        self.picture = picture
        self.scenario = load_scenario(session.options.scenario or CHANGED_SCENARIO)
        self.run: RunSession | None = None  # from begin() on
        self._stop_reason: str | None = None  # why the collaborator's answer stopped the robot between subtasks
        self.colours = shown_colours({n: p.color for n, p in self.scenario.assembly.parts.items()})
        self.view: CellView | None = None  # the live view's names and colours, once the scene is perceived
        self.live: LiveExecution | None = None  # while it executes
        self._plans = 0  # orders planned in this run: the page tells one plan's preview from the next
        self._stopped_by: str | None = None  # why the robot stopped, while the run waits on what to do next

    @property
    def begun(self) -> RunSession:
        """The run under way (:meth:`begin` starts it)."""
        if self.run is None:
            raise RuntimeError("StationRun: begin() must come first")
        return self.run

    # -- the steps ------------------------------------------------------------------------
    def begin(self) -> None:
        """Perceive the scene, show it, list the orders on offer."""
        session = self.session
        run = self.run = RunSession(self.db, self.model, out=session.out, scenario=self.scenario.source,
                                    clock=StageClock(), say=session.say)
        session.set_state(stage="perceiving", progress=None, refusal=None, plan=None, execution=None, feedback=None,
                          error=None, run={"id": run.record.id, "scenario": self.scenario.source,
                                           "model": f"model {self.model.model_id}"})
        session.say(f"run {run.record.id}: the camera looks at {self.scenario.source} ...")
        try:
            scene = run.perceive(self.scenario, self.originals, session.options.frames, bag=session.options.bag,
                                 picture=self.picture)
        except RefusedError as err:
            return self._refused(err.refusal, finish=True)
        assert run.phase is not None  # perceive() made it
        run.phase.show(scene, self.meshcat)
        names = obstacle_names(scene.obstacles, self.scenario.obstacles)
        self.view = CellView(self.meshcat, {n: self.colours[n] for n in scene.parts},
                             {name: _place(o) for name, o in zip(names, scene.obstacles)})
        self.view.decorate({n: _place(o) for n, o in scene.parts.items()})
        session.set_state(scene=self._scene_state(), orders=self._orders(), stage="choose", chosen=None)
        session.say(f"the camera finds {', '.join(scene.parts) or 'no parts'} and {len(scene.obstacles)} "
                    f"obstacle(s); choose an order")
        for line in perceived_as_lines(scene):
            session.say(line)
        if scene.missing:
            self._refused(missing_parts_refusal(scene.missing, "then New run"), finish=False)

    def handle(self, name: str, arguments: dict) -> None:
        """Do a command of this run (its arguments checked by :mod:`lfd.station.commands`)."""
        if name == "order":
            self.choose(arguments)
        elif name == "execute" and self._looked_behind(arguments):
            self.execute()
        elif name == "feedback":
            self.rate(arguments["positive"], arguments.get("comment", ""))
        elif name in ("come_back", "plan_rest", "end_run") and self._offered(name):
            {"come_back": self.come_back, "plan_rest": self.plan_rest, "end_run": self.end_run}[name]()

    def _looked_behind(self, arguments: dict) -> bool:
        """Whether the plan may run as far as what the camera cannot see goes: it goes
        nowhere behind a tool, or the person said that space is clear; if not, the page
        says why."""
        question = None if self.begun.plan is None else hidden_space_question(self.begun.plan)
        if question is None or arguments.get("hidden_space_clear") is True:
            return True
        reason = f"{question} Look, tick that the space is clear, then Execute"
        self.session.set_state(refusal={"stage": "execute", "kind": "hidden space", "reason": reason})
        self.session.say(f"not executed: {reason}")
        return False

    def _offered(self, name: str) -> bool:
        """Whether the stop's summary offers ``name`` now; if not, the page says why."""
        cell = self.begun.stopped
        if cell is not None and any(a["command"] == name for a in self._stop_actions()):
            return True
        reason = ("the robot was not stopped" if cell is None else
                  "both arms are at rest already" if name == "come_back" else
                  "an arm is not at rest yet: bring it back first" if cell is not None and not cell.at_rest else
                  "nothing is left to plan")
        self.session.set_state(refusal={"stage": "order", "kind": "order", "reason": f"{name}: not now ({reason})"})
        self.session.say(f"{name.replace('_', ' ')}: not now ({reason})")
        return False

    def close_unexecuted(self) -> None:
        """A new run starts: this one, planned but not executed, is recorded as declined;
        one a stop left open, as interrupted."""
        if self.run is None:
            return
        if self.run.record.stage == "planning":
            self.run.finish("declined")
        elif self.run.record.stage == "executing":  # a stop left it open (New run is refused while it moves)
            self.end_run(then="a new run")

    def keep_view_fresh(self) -> None:
        """What the 3-D view is due to be sent again (the cell thread, between commands)."""
        if self.view is not None:
            self.view.send_again_if_due()

    def let_go_of_the_cell(self) -> None:
        """The simulated cell a stop kept is let go of (the run is over)."""
        if self.run is not None and self.run.phase is not None:
            self.run.phase.stopped = None

    def choose(self, arguments: dict) -> None:
        """The order chosen from those on offer (``sequence_id``) or composed (``order``),
        then adapted, planned and verified."""
        session, run = self.session, self.begun
        try:
            if arguments.get("sequence_id") is not None:
                wanted = int(arguments["sequence_id"])
                chosen = next(s for s in run.library.all() if s.id == wanted)
            else:
                chosen = run.compose(str(arguments.get("order", "")))
        except (SequenceError, StopIteration, ValueError) as err:
            reason = str(err) if isinstance(err, SequenceError) else f"no order {arguments.get('sequence_id')!r}"
            session.set_state(refusal={"stage": "order", "kind": "order", "reason": reason})
            session.say(f"that order is refused: {reason}")
            return
        run.choose(chosen)
        self._plans += 1
        session.set_state(stage="planning", refusal=None, plan=None, orders=self._orders(),
                          chosen={"id": chosen.id, "order": list(chosen.order), "plan": self._plans,
                                  "typed": arguments.get("sequence_id") is None,
                                  "described": run.describe(chosen.order)})
        session.say(f"order {chosen.id}: {run.describe(chosen.order)}; adapting, planning and verifying ...")
        try:
            plan = run.plan_order(progress=session.show_progress)
        except RefusedError as err:
            return self._refused(err.refusal, finish=False)
        finally:
            session.set_state(progress=None)
        session.set_state(plan=self._plan_state())
        refusal = verification_refusal(plan)
        if refusal is not None:
            return self._refused(refusal, finish=False)
        session.set_state(stage="verified")
        session.say("verified: watch the motion in the 3-D view (pause or drag it under Animations), read the "
                    "report, then Execute")
        question = hidden_space_question(plan)
        if question is not None:
            session.say(f"{question[0].upper()}{question[1:]} Execute only once you have looked and it is")

    def execute(self) -> None:
        """The verified plan in the simulator, live in meshcat, the go-ahead after each subtask."""
        session, run = self.session, self.begun
        session.fresh_run()
        carrying_on = run.stopped is not None  # the rest of the order, in the cell the stop left: its view stays
        if not carrying_on:
            self.meshcat.Delete()
        if run.plan is None:
            raise RuntimeError("StationRun: execute() needs a verified plan")
        first = run.plan.order[0]
        session.set_state(stage="executing", execution={"done": [], "current": first, "waiting_for": None,
                                                        "next": None, "halted_during": None, "reason": None,
                                                        "stop": None, "timeline": [], "simulated_s": 0.0,
                                                        "segment": None, "rate": None, "behind": False,
                                                        "target_rate": session.options.realtime_rate})
        session.say(f"executing {first} ...")
        self._stop_reason = None
        assert self.view is not None and run.scene is not None  # begin() perceived the scene
        self.view.drawn_as(run.scene.bodies)  # the simulator draws each part as its body
        live = self.live = LiveExecution(session, self.view, session.options.realtime_rate, measured=self._measured)
        outcome = run.execute(self._between, meshcat=self.meshcat, halt=session.halting,
                              realtime_rate=session.options.realtime_rate, watch=live)
        if outcome.complete:
            session.update_execution(current=None, waiting_for=None, next=None)
            session.set_state(stage="rate")
            session.say(("success" if outcome.success else "NOT a success") + ": both arms are back at rest; "
                        "rate the order")
            return
        reason = self._stop_reason or session.halt_reason or "stopped"
        self._stopped_by = reason
        summary = stop_summary(reason=reason, outcome=outcome, halt=live.halt, order=run.plan.order,
                               actions=self._stop_actions())
        session.update_execution(current=None, waiting_for=None, next=None, halted_during=outcome.halted_during,
                                 reason=reason, stop=summary)
        if reason in (_STOPPED_BY["gone"], _STOPPED_BY["shutdown"]):
            # Nobody is there to say what next: the run ends here.
            session.update_execution(stop=dict(summary, actions=[]))
            return self.end_run()
        session.set_state(stage="stopped")
        session.say(f"run {run.record.id} stopped: {summary['headline']}")

    # -- after a stop -------------------------------------------------------------------
    def _stop_actions(self) -> list:
        """What the page offers once the robot stopped: {command, label} each."""
        cell = self.begun.stopped
        actions = []
        if cell is not None and not cell.at_rest and not cell.stranded:
            way, planned = cell.way_back(), cell.planned()
            label = {"put back": f"Put {planned.pick} back where it was taken, the {planned.arm} arm to rest",
                     "back from the approach": f"Bring the {planned.arm} arm back to rest along its approach",
                     "retreat": f"Let the {planned.arm} arm retreat to rest ({planned.pick} stays placed)"}[way.kind]
            actions.append({"command": "come_back", "label": label})
        elif cell is not None and cell.at_rest and cell.not_done:
            actions.append({"command": "plan_rest", "label": "Plan the rest from here: " + ", ".join(cell.not_done)})
        actions.append({"command": "end_run", "label": "End the run (recorded as interrupted)"})
        return actions

    def come_back(self) -> None:
        """The stopped arm back to rest along the way it came, live in the view."""
        session, run = self.session, self.begun
        session.fresh_run()
        cell = run.stopped
        assert cell is not None and cell.subtask is not None
        session.update_execution(current=f"{cell.subtask}, the way back")
        session.set_state(stage="executing", refusal=None)
        session.say("the arm comes back to rest along the way it came ...")
        assert self.view is not None
        live = self.live = LiveExecution(session, self.view, session.options.realtime_rate, measured=self._measured)
        way = run.come_back(halt=session.halting, realtime_rate=session.options.realtime_rate, watch=live)
        self._after_way_back(way.line())

    def _after_way_back(self, line: str) -> None:
        """The stop's account once the way back is over (or stopped too): ``line`` says what it did."""
        session, run = self.session, self.begun
        stop = dict(session.state()["execution"]["stop"] or {})
        cell = run.stopped
        at_rest = cell is not None and cell.at_rest
        stop.update(headline=f"{self._stopped_by}; then {line}",
                    arms=["both arms at rest"] if at_rest else stop.get("arms", []),
                    held=[] if at_rest else stop.get("held", []),
                    done=[] if cell is None else list(cell.done), not_done=[] if cell is None else cell.not_done,
                    actions=self._stop_actions(), next_steps=self._next_steps_after_way_back(at_rest))
        session.update_execution(stop=stop)
        session.set_state(stage="stopped")
        session.say(line)

    def _next_steps_after_way_back(self, at_rest: bool) -> list:
        if at_rest:
            return ["Plan the rest from here: the subtasks not done are planned and verified again in the cell as "
                    "it is now (the fastened parts at their goals), then executed with your go-ahead as before.",
                    "End the run: it is recorded as interrupted and not rated."]
        return ["The way back was stopped too: on a real cell, bring the arm to rest by hand (take the part off "
                "the cup first).", "End the run: it is recorded as interrupted and not rated."]

    def plan_rest(self) -> None:
        """The subtasks not done planned and verified again from here; then Execute."""
        session, run = self.session, self.begun
        cell = run.stopped
        assert cell is not None
        self._plans += 1
        order = cell.not_done
        described = run.describe(order)
        chosen = session.state()["chosen"] or {}
        session.set_state(stage="planning", refusal=None, plan=None,
                          chosen=dict(chosen, order=order, plan=self._plans, typed=False, rest=True,
                                      described=f"the rest from here: {described}"))
        session.say(f"the rest of the order from here ({described}): adapting, planning and verifying ...")
        try:
            plan = run.plan_rest(progress=session.show_progress)
        except RefusedError as err:
            session.set_state(progress=None, stage="stopped", refusal=err.refusal.to_dict())
            session.say(f"{err.refusal.stage} refused: {err.refusal.reason}")
            return
        finally:
            session.set_state(progress=None)
        session.set_state(plan=self._plan_state())
        refusal = verification_refusal(plan)
        if refusal is not None:
            session.set_state(stage="stopped", refusal=refusal.to_dict())
            session.say(f"{refusal.stage} refused: {refusal.reason}; End the run or New run")
            return
        session.set_state(stage="verified")
        session.say("verified: the rest of the order may go on from here; watch it in the 3-D view, then Execute")

    def end_run(self, then: str = "") -> None:
        """The run a stop left is ended: recorded as interrupted, not rated."""
        run = self.begun
        run.finish("interrupted", interrupted_by=self._stopped_by or "stopped")
        self.let_go_of_the_cell()
        self.session.tidy_memory()
        self.session.set_state(stage="done")
        self.session.say(f"run {run.record.id} ended after the stop: recorded as interrupted"
                         + (f" ({then})" if then else ""))

    def rate(self, positive: bool, comment: str) -> None:
        run = self.begun
        run.rate((positive, comment))
        run.finish("executed")
        self.session.tidy_memory()  # the run is over: before the page says so, so that nothing waits on it
        self.session.set_state(stage="done", feedback={"positive": positive, "comment": comment},
                               orders=self._orders())

    def interrupted(self, reason: str) -> None:
        """A fault stopped the run: a run under way is recorded as interrupted."""
        if self.run is not None and self.run.record.stage in ("planning", "executing"):
            self.run.finish("interrupted", interrupted_by=reason)

    def shut_down(self, reason: str) -> None:
        """The station goes away: a run that executes is recorded as interrupted; one that
        never began to execute (perceived, maybe planned) as declined, as New run does."""
        if self.run is None:
            return
        self.let_go_of_the_cell()
        if self.run.record.stage == "executing":
            self.run.finish("interrupted", interrupted_by=reason)
        elif self.run.record.stage == "planning":
            self.run.finish("declined", ended_by=reason)

    # -- between subtasks ---------------------------------------------------------------
    def _between(self, done, remaining) -> bool:
        """The page's account of the subtask ``done`` (the view shows it by now); the
        collaborator's go-ahead for the next, its part and arm marked in the view."""
        session = self.session
        state = session.state()["execution"]
        done_row = {"key": done.key, "part": done.part, "line": execution_line(done), "fastened": done.fastened,
                    "at_goal": done.at_goal}
        if not remaining:
            session.update_execution(done=state["done"] + [done_row], current=None)
            return True
        following = self._next_subtask(remaining[0])
        session.update_execution(done=state["done"] + [done_row], current=None, waiting_for=remaining[0],
                                 next=following)
        session.set_state(stage="waiting")
        outcome = (f"{done.part} is fastened to the base" if done.fastened
                   else f"{done.part} could not be fastened ({done.message})")
        session.say(f"{done.key} done: {outcome}. Next: {remaining[0]}, the {following['arm']} arm takes "
                    f"{following['part']} to {following['place']}")
        answer = session.wait_for_go_ahead()
        assert self.view is not None
        self.view.highlight()
        if answer == "continue":
            session.update_execution(current=remaining[0], waiting_for=None, next=None)
            session.set_state(stage="executing")
            session.say(f"executing {remaining[0]} ...")
            return True
        self._stop_reason = _STOPPED_BY[answer]
        return False

    def _next_subtask(self, key: str) -> dict:
        """The page's words on the subtask ``key`` about to start; its part and arm marked
        in the view."""
        subtask = self.model.task.subtask(key)
        live, view = self.live, self.view
        assert live is not None and view is not None
        view.highlight(part_place=live.places.get(subtask.pick), cup=live.cups.get(subtask.arm))
        return {"key": key, "arm": subtask.arm, "part": subtask.pick, "place": subtask.place}

    def _measured(self, places: dict, after: str) -> None:
        """The scene table's parts where the simulator has them after the subtask ``after``."""
        scene = self.session.state()["scene"]
        if scene is None:
            return
        for row in scene["parts"]:
            place = places.get(row["name"])
            if place is not None:
                row.update(x_m=place.x_m, y_m=place.y_m, yaw_deg=place.yaw_deg)
        self.session.set_state(scene=dict(scene, measured_after=after))

    # -- what the page shows ------------------------------------------------------------
    def _scene_state(self) -> dict:
        catalogue = self.scenario.assembly.parts
        scene = self.begun.scene
        assert scene is not None  # shown only once perceived

        def row(name, obj, rgba):
            return {"name": name, "x_m": float(obj.position[0]), "y_m": float(obj.position[1]),
                    "yaw_deg": float(np.degrees(obj.yaw)), "size_mm": [round(1000 * v, 1) for v in obj.size],
                    "colour": "rgb({}, {}, {})".format(*(int(255 * c) for c in rgba[:3]))}

        names = obstacle_names(scene.obstacles, self.scenario.obstacles)
        return {"parts": [row(n, o, self.colours.get(n, catalogue[n].color)) for n, o in scene.parts.items()],
                "obstacles": [row(f"{name} (obstacle)", o, OBSTACLE_RGBA) for name, o in zip(names, scene.obstacles)],
                "missing": list(scene.missing), "measured_after": None}

    def _orders(self) -> list:
        rows = []
        for offer in self.begun.offered():
            info, latest = offer.sequence, offer.latest
            rows.append({"id": info.id, "order": list(info.order), "source": info.source,
                         "described": offer.described,
                         "rating": "not rated" if latest is None else ("positive" if latest.positive else "negative"),
                         "comment": "" if latest is None else latest.comment, "learned": offer.learned})
        return rows

    def _plan_state(self) -> dict:
        plan = self.begun.plan
        assert plan is not None  # shown only once planned
        rows = []
        for s in plan.subtasks:
            closest = None if s.verdict is None else s.verdict.closest
            groups = None if s.verdict is None else s.verdict.clearance_groups
            rows.append({"key": s.key, "arm": s.arm, "pick": s.pick, "passed": s.passed,
                         "clearance_mm": None if closest is None else round(1000 * closest.distance, 1),
                         "pair": None if closest is None else f"{closest.robot_body} / {closest.other_body}",
                         "transit": None if groups is None else _group_state(groups.smallest_transit(), groups),
                         "grasp": None if groups is None else _group_state(groups.approach["grasp"], groups),
                         "release": None if groups is None else _group_state(groups.approach["release"], groups),
                         "violations": [v.describe() for v in s.violations[:3]]})
        return {"passed": plan.passed, "order": list(plan.order), "subtasks": rows,
                "hidden_space": hidden_space_question(plan),
                "report": "plan/report.html", "preview": "plan/preview.html" if plan.passed else None}

    # -- endings ------------------------------------------------------------------------
    def _refused(self, refusal, finish: bool) -> None:
        """Show ``refusal`` on the page; with ``finish`` the run ends refused (otherwise the
        collaborator may choose another order, or start a new run)."""
        self.session.set_state(stage="refused" if not finish else "done", refusal=refusal.to_dict())
        self.session.say(f"{refusal.stage} refused: {refusal.reason}")
        if finish:
            self.begun.refused(refusal)


def _group_state(group, groups) -> dict:
    """One group of a subtask's clearance (verify.clearance_groups.GroupClearance) as the
    page shows it: mm (None: nothing within ``at_least_mm``), the required margin, the pair."""
    c = group.closest
    return {"group": group.group, "mm": None if c is None else round(1000 * c.distance, 1),
            "at_least_mm": round(1000 * groups.influence_m, 1), "required_mm": round(1000 * group.required_m, 1),
            "pair": None if c is None else f"{c.robot_body} / {c.other_body}"}


def _place(obj) -> PartPlace:
    """A perceived object's place (its centre, its turn about z)."""
    return PartPlace(float(obj.position[0]), float(obj.position[1]), float(obj.position[2]),
                     float(np.degrees(obj.yaw)))
