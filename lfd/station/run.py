"""One run at the station: the scene perceived, an order chosen, planned and verified,
executed with the collaborator's go-ahead, rated. Runs in the station's cell thread."""

from __future__ import annotations

import json

import numpy as np

__all__ = ["StationRun"]

_OBSTACLE_RGBA = (0.62, 0.18, 0.78, 1.0)  # as workcell.station draws obstacles


class StationRun:
    """A run of the online phase, with its record in the robot database."""

    def __init__(self, session, db, model, originals: list, meshcat):
        from lfd.online import OnlinePhase, StageClock
        from lfd.sequences import SequenceLibrary
        from workcell import load_scenario
        from workcell.scenario import CHANGED_SCENARIO

        self.session, self.db, self.model, self.meshcat = session, db, model, meshcat
        options = session.options
        self.scenario = load_scenario(options.scenario or CHANGED_SCENARIO)
        self.clock = StageClock()
        self.phase = OnlinePhase(self.scenario, originals, model, options.frames, self.clock)
        self.library = SequenceLibrary(db, model.task)
        self.record = None
        self.scene = self.plan = self.chosen = self.outcome = None
        self.summary: dict = {}
        self._figures: dict = {}  # the plan report's figures, drawn once for its writes before and after it ran

    # -- the steps ------------------------------------------------------------------------
    def begin(self) -> None:
        """Perceive the scene, show it, list the orders on offer."""
        from lfd.online import RefusedError
        from lfd.run_record import RunRecord

        session = self.session
        self.record = RunRecord.start(self.db, self.scenario.source, str(session.out), self.model.model_id)
        self.summary = {"run_id": self.record.id, "scenario": self.scenario.source, "model_id": self.model.model_id}
        session._set(stage="perceiving", progress=None, refusal=None, plan=None, execution=None, feedback=None,
                     error=None, run={"id": self.record.id, "scenario": self.scenario.source,
                                      "model": f"model {self.model.model_id}"})
        session._say(f"run {self.record.id}: the camera looks at {self.scenario.source} ...")
        try:
            self.scene = self.phase.perceive()
        except RefusedError as err:
            return self._refused(err.refusal, finish=True)
        self._show_scene()
        session._set(scene=self._scene_state(), orders=self._orders(), stage="choose")
        session._say(f"the camera finds {', '.join(self.scene.parts) or 'no parts'} and "
                     f"{len(self.scene.obstacles)} obstacle(s); choose an order")
        if self.scene.missing:
            self._refused(self.phase_refusal_missing(), finish=False)

    def handle(self, name: str, arguments: dict) -> None:
        """Do a command of this run (its arguments checked by :mod:`lfd.station.commands`)."""
        if name == "order":
            self.choose(arguments)
        elif name == "execute":
            self.execute()
        elif name == "feedback":
            self.rate(arguments["positive"], arguments.get("comment", ""))

    def close_unexecuted(self) -> None:
        """A new run starts: this one, planned but not executed, is recorded as declined."""
        if self.record is not None and self.record.stage == "planning":
            self._finish("declined")

    def choose(self, arguments: dict) -> None:
        """The order chosen from those on offer (``sequence_id``) or composed (``order``),
        then adapted, planned and verified."""
        from lfd.online import RefusedError, plan_context, verification_refusal
        from lfd.sequences import SequenceError
        from verify.plan_files import write_plan_folder

        session = self.session
        try:
            if arguments.get("sequence_id") is not None:
                wanted = int(arguments["sequence_id"])
                self.chosen = next(s for s in self.library.all() if s.id == wanted)
            else:
                self.chosen = self.phase.choose(self.library, str(arguments.get("order", "")))
        except (SequenceError, StopIteration, ValueError) as err:
            reason = str(err) if isinstance(err, SequenceError) else f"no order {arguments.get('sequence_id')!r}"
            session._set(refusal={"stage": "order", "kind": "order", "reason": reason})
            session._say(f"that order is refused: {reason}")
            return
        self.record.chose(self.chosen.id)
        self.summary.update(order=self.chosen.order, sequence_id=self.chosen.id)
        session._set(stage="planning", refusal=None, plan=None, orders=self._orders())
        session._say(f"order {self.chosen.id}: {', '.join(self.chosen.order)}; adapting, planning and verifying ...")
        try:
            self.plan = self.phase.plan(self.scene, self.chosen.order, progress=session.show_progress)
        except RefusedError as err:
            return self._refused(err.refusal, finish=False)
        finally:
            session._set(progress=None)
        folder = session.out / "plan"
        self._context = plan_context(self.phase, self.plan.order, folder, {"learning report": "../learning.html",
                                                                           "the run's record": "../run.json"})
        self._folder = folder
        write_plan_folder(folder, self.plan, self._context, figures=self._figures)
        session._set(plan=self._plan_state())
        refusal = verification_refusal(self.plan)
        if refusal is not None:
            return self._refused(refusal, finish=False)
        session._set(stage="verified")
        session._say("verified: watch the motion in the 3-D view (pause or drag it under Animations), read the "
                     "report, then Execute")

    def execute(self) -> None:
        """The verified plan in the simulator, live in meshcat, the go-ahead after each subtask."""
        from verify.plan_files import write_plan_folder

        session = self.session
        session.fresh_run()
        self.record.executing()
        self.meshcat.Delete()
        session._set(stage="executing", execution={"done": [], "current": self.plan.order[0], "waiting_for": None,
                                                   "halted_during": None, "reason": None})
        session._say(f"executing {self.plan.order[0]} ...")
        self._stop_reason = None
        self.outcome = self.phase.execute(self.plan, after_subtask=self._between, meshcat=self.meshcat,
                                          halt=session.halting, realtime_rate=session.options.realtime_rate)
        execution = self.outcome.to_dict()
        self.summary["execution"] = execution
        write_plan_folder(self._folder, self.plan, self._context, execution=execution, figures=self._figures)
        state = session.state()["execution"]
        if self.outcome.complete:
            session._set(stage="rate", execution=dict(state, current=None, waiting_for=None))
            session._say(("success" if self.outcome.success else "NOT a success") + ": rate the order")
            return
        reason = self._stop_reason or session.halt_reason or "stopped"
        session._set(stage="done", execution=dict(state, current=None, waiting_for=None,
                                                  halted_during=self.outcome.halted_during, reason=reason))
        self._finish("interrupted", interrupted_by=reason)
        session._say(f"run {self.record.id} interrupted ({reason}) after "
                     f"{', '.join(s.key for s in self.outcome.subtasks) or 'nothing'}")

    def rate(self, positive: bool, comment: str) -> None:
        session = self.session
        self.phase.rate(self.library, self.chosen.id, positive, comment)
        self.summary["feedback"] = {"positive": positive, "comment": comment}
        self._finish("executed")
        session._set(stage="done", feedback={"positive": positive, "comment": comment}, orders=self._orders())
        session._say(f"stored {'positive' if positive else 'negative'} feedback on order {self.chosen.id}"
                     + ("" if positive else ": it will not be offered again"))

    def interrupted(self, reason: str) -> None:
        """The station goes away: a run under way is recorded as interrupted."""
        if self.record is not None and self.record.stage in ("planning", "executing"):
            self._finish("interrupted", interrupted_by=reason)

    # -- between subtasks ---------------------------------------------------------------
    def _between(self, done, remaining) -> bool:
        from lfd.online import execution_line

        session = self.session
        self.record.executed(done.key)
        state = session.state()["execution"]
        state["done"].append({"key": done.key, "part": done.part, "line": execution_line(done),
                              "fastened": done.fastened, "at_goal": done.at_goal})
        if not remaining:
            session._set(execution=dict(state, current=None))
            return True
        session._set(stage="waiting", execution=dict(state, current=None, waiting_for=remaining[0]))
        session._say(f"{done.part} {'fastened' if done.fastened else 'could not be fastened'}: may the robot go on "
                     f"with {remaining[0]}?")
        answer = session.wait_for_go_ahead()
        if answer == "continue":
            session._set(stage="executing", execution=dict(state, current=remaining[0], waiting_for=None))
            session._say(f"executing {remaining[0]} ...")
            return True
        self._stop_reason = {"stop": "Stop pressed", "gone": "the driving browser went away",
                             "shutdown": "the station was shut down"}[answer]
        return False

    # -- what the page shows ------------------------------------------------------------
    def _show_scene(self) -> None:
        """What the robot believes is on the table, in meshcat: the cell with the parts and
        obstacles where perception put them (the parts in their identities' colours, the
        obstacles in the obstacles' colour; the page's table says which is which)."""
        from dataclasses import replace

        from verify.preview import frame_table
        from workcell.scenario import ObjectPose, Obstacle
        from workcell.station import build_station

        def pose(obj):
            return ObjectPose(xy=(float(obj.position[0]), float(obj.position[1])),
                              yaw_deg=float(np.degrees(obj.yaw)), z=float(obj.position[2]))

        believed = replace(self.scenario, parts={name: pose(obj) for name, obj in self.scene.parts.items()},
                           obstacles=tuple(Obstacle(f"obstacle_{k + 1}", pose(obj), tuple(float(v) for v in obj.size))
                                           for k, obj in enumerate(self.scene.obstacles)))
        self.meshcat.Delete()
        station = build_station(believed, meshcat=self.meshcat, cameras=False)
        station.diagram.ForcedPublish(station.create_context())
        frame_table(self.meshcat)

    def _scene_state(self) -> dict:
        catalogue = self.scenario.assembly.parts

        def row(name, obj, rgba):
            return {"name": name, "x_m": float(obj.position[0]), "y_m": float(obj.position[1]),
                    "yaw_deg": float(np.degrees(obj.yaw)), "size_mm": [round(1000 * v, 1) for v in obj.size],
                    "colour": "rgb({}, {}, {})".format(*(int(255 * c) for c in rgba[:3]))}

        return {"parts": [row(n, o, catalogue[n].color) for n, o in self.scene.parts.items()],
                "obstacles": [row(f"obstacle {k + 1}", o, _OBSTACLE_RGBA) for k, o in enumerate(self.scene.obstacles)],
                "missing": list(self.scene.missing)}

    def _orders(self) -> list:
        offered = self.phase.offered(self.library)
        task = self.model.task
        out = []
        for info in offered:
            latest = info.feedback[-1] if info.feedback else None
            out.append({"id": info.id, "order": list(info.order), "source": info.source,
                        "described": ", ".join(f"{k} ({task.subtask(k).pick})" for k in info.order),
                        "rating": "not rated" if latest is None else ("positive" if latest.positive else "negative"),
                        "comment": "" if latest is None else latest.comment, "learned": info.order == task.order})
        return out

    def _plan_state(self) -> dict:
        rows = []
        for s in self.plan.subtasks:
            closest = None if s.verdict is None else s.verdict.closest
            rows.append({"key": s.key, "arm": s.arm, "pick": s.pick, "passed": s.passed,
                         "clearance_mm": None if closest is None else round(1000 * closest.distance, 1),
                         "pair": None if closest is None else f"{closest.robot_body} / {closest.other_body}",
                         "violations": [v.describe() for v in s.violations[:3]]})
        return {"passed": self.plan.passed, "order": list(self.plan.order), "subtasks": rows,
                "report": "plan/report.html", "preview": "plan/preview.html" if self.plan.passed else None}

    # -- endings ------------------------------------------------------------------------
    def phase_refusal_missing(self):
        from lfd.online import Refusal

        return Refusal("perception", "part missing", f"the camera does not find {', '.join(self.scene.missing)} "
                                                     f"on the table: put the part back in view, then New run")

    def _refused(self, refusal, finish: bool) -> None:
        self.session._set(stage="refused" if not finish else "done", refusal=refusal.to_dict())
        self.session._say(f"{refusal.stage} refused: {refusal.reason}")
        if finish:
            self._finish("refused", reason=refusal.reason)

    def _finish(self, stage: str, **extra) -> None:
        from verify.plan_files import now
        from workcell.files import write_owned

        self.summary.update(stage=stage, seconds=dict(self.clock.seconds), **extra)
        if self.plan is not None:
            self.summary["plan"] = "plan"
            self.summary["verification"] = {
                s.key: {"passed": s.passed, "min_clearance_m": None if s.verdict is None else s.verdict.min_clearance_m}
                for s in self.plan.subtasks}
        self.record.finish(stage, self.summary)
        write_owned(self.session.out, "run.json",
                    json.dumps({"format": "lfd-run 2", "created": now(), **self.summary}, indent=2) + "\n",
                    what="run folder")
