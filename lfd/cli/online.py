"""``lfd perceive``, ``lfd adapt``, ``lfd plan`` and ``lfd execute``: the online phase a step
at a time (:class:`lfd.online.OnlinePhase`)."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from lfd.cli._common import (
    DEFAULT_SCENARIO,
    add_db,
    add_frames,
    add_json,
    add_scenario,
    command,
    existing_database,
    output_file,
    output_folder,
)
from lfd.cli._camera_bags import add_bag, scene_bag
from lfd.rgbd_bags import SceneBag
from lfd.scene_bag_records import bag_from_record, changed_since
from lfd.database import RobotDatabase
from lfd.identification import originals_from_demos
from lfd.learning import newest_or_learned_model
from lfd.learning_report import adaptation_report
from lfd.online import (
    OnlinePhase,
    execution_line,
    hidden_space_question,
    perceived_as_line,
    plan_context,
    seen_as_other_bodies,
    verdict_lines,
)
from lfd.sequences import check_order, parse_order
from lfd.task import TaskError, learn_task
from verify.plan import NotVerifiedError
from verify.plan_files import PLAN_FILES, check_scenario, now, read_plan_folder, write_plan_folder
from workcell import load_scenario
from workcell.errors import UserError, clip
from workcell.files import RECORD, folder_in_use, precheck
from workcell.pictures import draw_boxes
from workcell.reading import regular_file

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    perceive = command(commands, "perceive", "find and identify the objects on the table", _perceive)
    add_scenario(perceive)
    add_db(perceive, "; its demos' objects are the originals to identify")
    add_json(perceive)
    perceive.add_argument("--png", type=output_file, default="out/perception.png",
                          help="the image with the detections")
    add_frames(perceive)
    add_bag(perceive)
    adapt = command(commands, "adapt", "adapt the learned paths to the perceived scene", _adapt)
    add_json(adapt)
    adapt.add_argument("--report", type=output_file, default="out/adaptation.html",
                       help="the adaptation report (HTML)")
    plan = command(commands, "plan", "adapt, turn into joint trajectories and verify before execution", _plan)
    plan.add_argument("--out", type=output_folder, required=True,
                      help="folder for verification.json, report.html, preview.html (made if missing)")
    plan.add_argument("--demonstrated-arms", action="store_true",
                      help="keep every subtask on the arm its demos used: one that arm cannot do is refused, "
                           "not given to the other arm")
    plan.add_argument("--one-motion", action="store_true",
                      help="do every subtask in one motion: one that no single motion can do is refused, not "
                           "set down on a clear spot and picked up again there")
    for sub in (adapt, plan):  # both perceive a scene and adapt the stored model to it
        add_db(sub)
        add_scenario(sub, DEFAULT_SCENARIO)
        sub.add_argument("--sequence", default=None, help="an order of the subtasks (default: the learned one)")
        add_frames(sub)
        add_bag(sub)
    execute = command(commands, "execute", "verify a plan again in the scene now, then run it in the simulator",
                      _execute)
    execute.add_argument("--out", required=True, help="the folder 'lfd plan' wrote")
    execute.add_argument("--hidden-space-clear", action="store_true",
                         help="you looked behind the tools the plan goes behind, where the camera cannot see, and "
                              "the space there is clear (a plan that goes there is not run without it)")
    add_frames(execute)
    add_bag(execute)


def _phase(args, *, other_arm: bool = True, regrasp: bool = True):
    """(OnlinePhase of the scenario, the order) with the database's demos and model;
    ``other_arm``: whether the other arm may take a subtask, ``regrasp``: whether a
    subtask may be done in two motions (:class:`lfd.online.OnlinePhase`)."""
    scenario = load_scenario(args.scenario)
    bag = scene_bag(args)
    if bag is not None:
        bag.precheck(scenario.models)  # a bad bag or calibration before the database is touched
    with existing_database(args.db) as db:
        originals = originals_from_demos(db.demo(d.id) for d in db.demos())
        model = newest_or_learned_model(db, say=lambda text: print(text, file=sys.stderr))
    order = model.task.order if args.sequence is None else check_order(model.task, parse_order(model.task, args.sequence))
    return OnlinePhase(scenario, originals, model=model, frames=args.frames, bag=bag, other_arm=other_arm,
                       regrasp=regrasp), order


def _perceive(args) -> int:
    demos = {}
    if Path(args.db).exists():
        with RobotDatabase(args.db, read_only=True) as db:
            demos = {d.id: db.demo(d.id) for d in db.demos()}
    phase = OnlinePhase(load_scenario(args.scenario), originals_from_demos(demos.values()), frames=args.frames,
                        bag=scene_bag(args))
    scene = phase.perceive()
    result = scene.detections
    object_ids = {}
    try:
        object_ids = learn_task(demos).object_ids() if demos else {}
    except TaskError as err:
        result.warnings.append(f"no object IDs: {err}")
    identity = {obj.label: name for name, obj in scene.parts.items()} if demos else {}
    boxes = [(name, obj.position, obj.yaw, obj.size, "lime") for name, obj in scene.parts.items()]
    boxes += [(f"obstacle ({o.label})", o.position, o.yaw, o.size, "red") for o in scene.obstacles] if demos else \
        [(o.label, o.position, o.yaw, o.size, "yellow") for o in result.objects]
    png = draw_boxes(scene.frame.color, scene.frame.camera, boxes, args.png,
                     title=f"{len(result.objects)} objects on the table")
    if args.json:
        report = {"scenario": phase.scenario.source, "frames": args.frames,
                  "table_height_m": result.table_height, "objects": [o.to_dict() for o in result.objects],
                  "warnings": result.warnings, "seconds": result.seconds}
        if args.bag is not None:
            report["bag"] = args.bag
            if args.calibration is not None:
                report["calibration"] = args.calibration
        if demos:
            report["identification"] = {"parts": {n: o.to_dict() for n, o in scene.parts.items()},
                                        "obstacles": [o.to_dict() for o in scene.obstacles],
                                        "missing": list(scene.missing),
                                        "ids": {n: object_ids.get(n, []) for n in scene.parts}}
        print(json.dumps(report, indent=2))
        return 0
    _print_perception(scene, identity, object_ids, bool(demos))
    print(f"wrote {png}")
    return 0


def _print_perception(scene, identity: dict, object_ids: dict, identified: bool) -> None:
    result = scene.detections
    print(f"table at z = {result.table_height:.4f} m; {len(result.objects)} objects "
          f"({1000 * sum(result.seconds.values()):.0f} ms)")
    print(f"{'object':<10} {'x m':>8} {'y m':>8} {'z m':>7} {'yaw deg':>8} {'measured mm':>14}  identity")
    for measured in result.objects:
        name = identity.get(measured.label, "obstacle" if identified else "")
        obj = scene.parts.get(name, measured)
        label = name + (f" ({', '.join(object_ids[name])})" if name in object_ids else "")
        size = "x".join(f"{1000 * v:.0f}" for v in measured.size)
        flag = f"  (uncertain: {', '.join(obj.uncertain)})" if obj.uncertain else \
            "" if obj.measured_in_colour else "  (depth alone: no colour contrast)"
        print(f"{obj.label:<10} {obj.position[0]:8.4f} {obj.position[1]:8.4f} {obj.position[2]:7.4f} "
              f"{np.degrees(obj.yaw):8.2f} {size:>18}  {label}{flag}")
    if identified and scene.missing:
        print(f"not found: {', '.join(scene.missing)}")
    for warning in result.warnings:
        print(f"warning: {warning}")


def _adapt(args) -> int:
    phase, order = _phase(args)
    scene = phase.perceive()
    adapted = phase.adapt(scene, order)
    path = adaptation_report(phase.model, adapted, scene.parts, scene.obstacles, args.report)
    rows = []
    for result in adapted:
        subtask = phase.model.task.subtask(result.key)
        rows.append({"key": result.key, "arm": subtask.arm, "pick": subtask.pick, "place": subtask.place,
                     "moved": result.moved, "lifted_mm": {str(k): 1000 * v for k, v in result.lifted.items()},
                     "clearance_m": None if not np.isfinite(result.clearance) else result.clearance,
                     **result.errors()})
    seconds = phase.clock.seconds
    if args.json:
        print(json.dumps({"scenario": phase.scenario.source, "model_id": phase.model.model_id, "order": order,
                          "obstacles": len(scene.obstacles), "perception_s": seconds["perception"],
                          "adaptation_s": seconds["adaptation"], "subtasks": rows, "report": str(path)}, indent=2))
        return 0
    print(f"{phase.scenario.source}: {len(scene.parts)} parts, {len(scene.obstacles)} obstacles; "
          f"order {', '.join(order)}")
    print(f"{'subtask':<8} {'moved':>5} {'lifted':>6}  {'grasp mm/deg':>14}  {'release mm/deg':>14}  clearance")
    for row in rows:
        clearance = "-" if row["clearance_m"] is None else f"{1000 * row['clearance_m']:.0f} mm"
        print(f"{row['key']:<8} {sum(len(v) for v in row['moved'].values()):>5} {len(row['lifted_mm']):>6}  "
              f"{row['grasp_error_mm']:6.2f} / {row['grasp_error_deg']:5.2f}  "
              f"{row['release_error_mm']:6.2f} / {row['release_error_deg']:5.2f}  {clearance}")
    print(f"adapted in {1000 * seconds['adaptation']:.0f} ms; wrote {path}")
    return 0


def _plan(args) -> int:
    out = Path(args.out)
    precheck(out, what="plan folder", expect=PLAN_FILES)  # a folder of the user's is refused before the work
    with folder_in_use(out, what="plan folder", purpose="planned"):  # and one being executed, at once
        phase, order = _phase(args, other_arm=not args.demonstrated_arms, regrasp=not args.one_motion)
        scene = phase.perceive()
        print(f"{phase.scenario.source}: {len(scene.parts)} parts, {len(scene.obstacles)} obstacles; planning and "
              f"verifying {', '.join(order)} ...", file=sys.stderr)
        plan = phase.plan(scene, order)
        paths = write_plan_folder(out, plan, plan_context(phase, order, out))
    print("\n".join(verdict_lines(plan)))
    print(f"{'PASSED' if plan.passed else 'FAILED'}: wrote {', '.join(str(p) for p in paths)}"
          + ("; run 'lfd execute --out " + str(args.out) + "'" if plan.passed else "; nothing may be executed"))
    return 0 if plan.passed else 1


def _execute(args) -> int:
    out = Path(args.out)
    read_plan_folder(out)  # no plan there, or not a plan lfd wrote: refused before the folder is touched
    if not (out / RECORD).is_file():
        raise NotExecutedError(f"{out}: holds a plan, but not lfd's record of its files (copied without its hidden "
                               f"files?), so the execution could not be recorded there: copy the folder whole "
                               f"(cp -a), or plan again (lfd plan --out NEW)")
    with folder_in_use(out, what="plan folder", purpose="executed"):  # a re-plan meanwhile is refused at once
        stored = read_plan_folder(out)
        scenario = plan_scenario(stored)
        check_scenario(stored, scenario)
        bag = _execution_bag(args, stored)
        phase = OnlinePhase(scenario, list(stored.parts.values()), frames=args.frames, bag=bag)
        seen = "the camera sees now" if bag is None else f"in {bag.path}"
        print(f"{args.out}: verifying the plan again in the scene {seen} ...", file=sys.stderr)
        plan, scene = phase.verify_stored(stored)
        for part, body in seen_as_other_bodies(scene).items():
            print(perceived_as_line(part, body), file=sys.stderr)
        question = hidden_space_question(plan)
        if question is not None and not args.hidden_space_clear:
            raise NotExecutedError(f"{args.out}: {question} Nothing was run: look there, and if it is clear run "
                                   f"again with --hidden-space-clear")
        outcome = phase.execute(plan, after_subtask=lambda done, _: print(execution_line(done)) or True,
                                bodies=scene.bodies)
        for t, a, b in outcome.collisions[:5]:
            print(f"unintended contact at {t:.2f} s: {a} / {b}", file=sys.stderr)
        paths = _record_execution(out, stored, plan, outcome)
    print(f"{'success' if outcome.success else 'NOT a success'}; wrote {paths[0]} and {paths[2]}")
    return 0 if outcome.success else 1


def _execution_bag(args, stored) -> SceneBag | None:
    """The bag the plan is verified again in: ``--bag``'s, else the one it was planned
    from (refused when its bytes, or its calibration's, changed since), else None (the
    simulator's camera)."""
    if args.bag is not None or args.calibration is not None:
        return scene_bag(args)  # (a calibration alone is refused there)
    recorded = stored.context.scene_bag
    if not recorded:
        return None
    bag = bag_from_record(recorded, str(stored.folder))
    changed = changed_since(bag, recorded)
    if changed is not None:
        raise NotExecutedError(f"{stored.folder}: {changed}: it is not the scene the plan was made in, and nothing was "
                               f"executed; plan again from it (lfd plan --bag {clip(bag.path, 200)} --out NEW), or "
                               f"give the scene now with --bag")
    return bag


class NotExecutedError(UserError):
    """A plan folder that is not run: its execution could not be recorded, its record went elsewhere,
    or it goes where the camera cannot see without the collaborator's word that the space is clear."""


def plan_scenario(stored):
    """The scenario a stored plan names, read as any file a user names (a pipe, a device
    or a folder is refused, never opened)."""
    regular_file(stored.context.scenario, what=f"scenario the plan in {stored.folder} names", error=NotVerifiedError)
    return load_scenario(stored.context.scenario)


def _record_execution(out: Path, stored, plan, outcome) -> list:
    """The plan folder rewritten with what the simulator did; when the folder cannot take
    it, the record is written beside it (or in the temporary folder) and the refusal says where."""
    try:
        return write_plan_folder(out, plan, stored.context, execution=outcome.to_dict())
    except (UserError, OSError) as err:
        record = {"format": "lfd-execution 1", "plan": str(out), "executed": now(), "execution": outcome.to_dict(),
                  "verification": plan.to_dict()}
        where = _new_file_beside(out, json.dumps(record, indent=2) + "\n")
        verdict = "a success" if outcome.success else "NOT a success"
        raise NotExecutedError(f"the plan in {out} was executed ({verdict}), but the folder could not take its record "
                               f"({err}): the record is in {where}") from None


def _new_file_beside(out: Path, text: str) -> Path:
    """A new file (never one that exists) beside ``out``, else in the temporary folder."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    out = Path(os.path.abspath(out))  # "." has a name too
    for folder in (out.parent, Path(tempfile.gettempdir())):
        try:
            descriptor, name = tempfile.mkstemp(dir=folder, prefix=f"{out.name[:100]}.execution-{stamp}-",
                                                suffix=".json")
            with os.fdopen(descriptor, "w") as file:
                file.write(text)
            return Path(name)
        except OSError:
            continue
    print(text, file=sys.stderr)
    return Path("<stderr, above>")
