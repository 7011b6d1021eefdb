"""The ``lfd`` command line.

    lfd run [--scenario FILE] [--db DB] [--out DIR] [--seed S] [--sequence ORDER] [--yes]
    lfd evaluate --scenes N --seed S [--workers K] [--ray ADDRESS] --out DIR
    lfd scene show [--scenario FILE] --html OUT [--png OUT]
    lfd sim pick-place [--scenario FILE] [--part NAME] [--out DIR]
    lfd demo record [--scenario FILE] [--db DB] --count N --seed S [--workers K]
    lfd demo list [--db DB] [--json]
    lfd demo export [--db DB] ID OUT
    lfd demo import [--db DB] FILE
    lfd perceive [--scenario FILE] [--db DB] [--json] [--png OUT] [--frames N]
    lfd task show [--db DB] [--json] [--report OUT.html]
    lfd learn [--db DB] [--gaussians N|bic] [--select DS] [--w1 W] [--seed S] [--report OUT.html]
    lfd model show [--db DB] [--json]
    lfd adapt [--db DB] [--scenario FILE] [--sequence ORDER] [--json] [--report OUT.html]
    lfd plan [--db DB] [--scenario FILE] [--sequence ORDER] --out DIR
    lfd execute --out DIR
    lfd sequence list [--db DB] [--all] [--json]
    lfd sequence suggest [--db DB] ORDER [--json]
    lfd sequence feedback [--db DB] ID (--positive | --negative) [--comment TEXT]

The database defaults to ``lfd.db`` in the current directory (or ``$LFD_DB``).

Errors in the user's input (a bad scenario, an unreachable pose) end with a one-line
message naming the problem and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from workcell.camera import DEFAULT_FRAMES
from workcell.scenario import DEFAULT_SCENARIO


def _at_least_one(flag: str, value: int, fix: str) -> None:
    if value < 1:
        raise ValueError(f"{flag} {value}: {fix}")


def _run(args) -> int:
    from lfd.run import Collaborator, RunOptions, collaborative_run

    options = RunOptions(scenario=args.scenario, demo_scenario=args.demo_scenario, db=args.db, out=args.out,
                         seed=args.seed, sequence=args.sequence, yes=args.yes, demos=args.demos,
                         workers=args.workers, frames=args.frames)
    _at_least_one("--demos", args.demos, "the task needs at least one demo (the paper used nine)")
    try:
        return collaborative_run(options, Collaborator(assume_yes=args.yes))
    except KeyboardInterrupt:
        print("lfd: interrupted", file=sys.stderr)
        return 130


def _evaluate(args) -> int:
    import shlex

    from tqdm import tqdm

    from lfd.evaluation import evaluate, scene_jobs, summarise, write_evaluation
    from lfd.identification import originals_from_demos
    from lfd.learning import model_to_record
    from workcell import load_scenario

    _at_least_one("--scenes", args.scenes, "evaluate at least one scene")
    _at_least_one("--workers", args.workers, "use at least one")
    with _existing_database(args.db) as db:
        model = _stored_or_new_model(db)
        originals = [o.to_dict() for o in originals_from_demos(db.demo(d.id) for d in db.demos())]
    base = load_scenario(args.scenario)
    jobs = scene_jobs(base, model.task, args.scenes, args.seed)
    where = f"on Ray at {args.ray}" if args.ray else f"{args.workers} worker(s)"
    print(f"model {model.model_id}: {args.scenes} randomised scenes of {base.source}, seed {args.seed}, {where}",
          file=sys.stderr)
    counts = {"success": 0}
    start = time.perf_counter()
    with tqdm(total=len(jobs), desc="scenes", unit="scene", file=sys.stderr) as progress:
        def finished(record):
            counts["success"] += record["outcome"] == "success"
            progress.update(1)
            progress.set_postfix(success=f"{counts['success']}/{progress.n}")
            if record["outcome"] != "success":
                progress.write(f"scene {record['index']}: {record['outcome']}: {record['reason']}")

        records = evaluate(model_to_record(model), originals, jobs, args.workers, args.ray, finished)
    summary = summarise(records, time.perf_counter() - start, args.workers, args.ray)
    command = (f"lfd evaluate --scenes {args.scenes} --seed {args.seed} --workers {args.workers}"
               + (f" --ray {shlex.quote(args.ray)}" if args.ray else "") + f" --out {shlex.quote(str(args.out))}")
    paths = write_evaluation(summary, records, Path(args.out), command)
    print(f"success rate {100 * summary['success_rate']:.1f}% ({summary['outcomes']['success']}/{len(records)}); "
          f"{summary['collisions_executed']} executed motions collided; "
          + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v and k != "success"))
    print(f"{summary['scenes_per_minute']:.1f} scenes per minute; wrote {', '.join(str(p) for p in paths)}")
    return 0 if summary["collisions_executed"] == 0 else 1


def _scene_show(args) -> int:
    from pydrake.geometry import Meshcat

    from workcell import build_station, load_scenario
    from workcell.pictures import frame_cell, render_overview, write_html, write_png

    scenario = load_scenario(args.scenario)
    meshcat = Meshcat()
    station = build_station(scenario, meshcat=meshcat, overview_camera=bool(args.png))
    context = station.create_context()
    station.diagram.ForcedPublish(context)
    frame_cell(meshcat)
    print(f"wrote {write_html(meshcat, args.html)}")
    if args.png:
        overview, head = render_overview(station, context)
        print(f"wrote {write_png([overview, head], ['cell', 'head camera'], args.png)}")
    return 0


def _sim_pick_place(args) -> int:
    from pydrake.geometry import Meshcat

    from workcell import (
        ArmKinematics,
        Executor,
        build_station,
        load_scenario,
        pick_and_place_plan,
    )
    from workcell.pictures import frame_cell, write_html
    from workcell.scripted import goal_pick_place

    scenario = load_scenario(args.scenario)
    assembly = scenario.assembly
    if args.part not in assembly.goal:
        raise ValueError(f"--part {args.part}: not a part with a goal; choose one of {', '.join(assembly.goal)}")
    for name in (args.part, assembly.base):
        if name not in scenario.parts:
            raise ValueError(f"--part {args.part}: {name} is not in the scene {scenario.source}")
    arm = next(s.arm for s in assembly.demonstrated_sequence if s.part == args.part)
    station = build_station(scenario)
    task = goal_pick_place(station, station.create_context(), args.part, arm)
    plan = pick_and_place_plan(ArmKinematics(scenario.models, arm), task)
    print(f"{arm} arm moves {args.part} to its goal: {plan.end_time:.1f} s of motion")
    meshcat = Meshcat()
    executor = Executor(scenario, plan, meshcat=meshcat)
    station = executor.station
    station.visualizer.StartRecording(False)
    start = time.perf_counter()
    result = executor.run()
    wall = time.perf_counter() - start
    station.visualizer.StopRecording()
    station.visualizer.PublishRecording()
    frame_cell(meshcat)
    error = result.placement[args.part]
    out = Path(args.out)
    summary = {
        "part": args.part,
        "arm": arm,
        "placement_error_mm": 1000 * error.position_m,
        "placement_error_deg": error.angle_deg,
        "simulated_s": float(result.times[-1]),
        "wall_s": wall,
        "real_time_factor": float(result.times[-1]) / wall,
    }
    html = write_html(meshcat, out / "pick_place.html")
    (out / "pick_place.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"placed {error.position_m * 1000:.2f} mm, {error.angle_deg:.2f} deg from the goal "
          f"(simulated {summary['simulated_s']:.1f} s in {wall:.1f} s)")
    print(f"wrote {html} and {out / 'pick_place.json'}")
    return 0


def _demo_record(args) -> int:
    from tqdm import tqdm

    from lfd.database import RobotDatabase
    from lfd.recording import record_demos
    from workcell import load_scenario

    _at_least_one("--count", args.count, "record at least one demo")
    _at_least_one("--workers", args.workers, "use at least one")
    scenario = load_scenario(args.scenario)
    with RobotDatabase(args.db) as db, tqdm(total=args.count, desc="recording demos", unit="demo",
                                            file=sys.stderr) as progress:
        def stored(demo_id, demo):
            progress.update(1)
            progress.write(f"demo {demo_id}: {demo.teacher}, {demo.duration:.1f} s, {len(demo.samples)} samples")

        record_demos(db, scenario, args.seed, range(args.count), args.workers, stored)
    return 0


def _demo_list(args) -> int:
    from lfd.database import RobotDatabase

    with RobotDatabase(args.db) as db:
        demos = db.demos()
    if args.json:
        print(json.dumps([d.to_dict() for d in demos], indent=2))
        return 0
    if not demos:
        print(f"{args.db}: no demos; record some with 'lfd demo record --count 9 --seed 0'")
        return 0
    print(f"{'id':>4} {'teacher':<10} {'seed':>10} {'origin':<10} {'samples':>8} {'duration s':>10}")
    for d in demos:
        seed = "-" if d.seed is None else str(d.seed)
        print(f"{d.id:>4} {d.teacher:<10} {seed:>10} {d.origin:<10} {d.n_samples:>8} {d.duration_s:>10.1f}")
    return 0


def _demo_export(args) -> int:
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    with RobotDatabase(args.db) as db:
        demo = db.demo(args.id)
    print(f"wrote {write_demo_file(demo, args.out)}")
    return 0


def _demo_import(args) -> int:
    from lfd.database import RobotDatabase
    from lfd.demo import read_demo_file
    from workcell import ARMS, ArmKinematics, load_scenario

    scenario = load_scenario(args.scenario)
    kinematics = {arm: ArmKinematics(scenario.models, arm) for arm in ARMS}
    demo = read_demo_file(args.file, kinematics=kinematics)
    with RobotDatabase(args.db) as db:
        demo_id = db.add_demo(demo, source=str(args.file), origin="imported")
    print(f"imported {args.file} as demo {demo_id} ({demo.teacher}, {len(demo.samples)} samples)")
    return 0


def _perceive(args) -> int:
    from lfd.database import RobotDatabase
    from lfd.identification import identify, originals_from_demos
    from lfd.task import TaskError, learn_task
    from workcell import build_station, load_scenario
    from workcell.camera import capture
    from workcell.perception import perceive_frame
    from workcell.pictures import draw_boxes

    scenario = load_scenario(args.scenario)
    station = build_station(scenario)
    context = station.create_context()
    frame = capture(station, context, frames=args.frames)
    result = perceive_frame(frame)
    originals, object_ids = [], {}
    if Path(args.db).exists():
        with RobotDatabase(args.db) as db:
            demos = {d.id: db.demo(d.id) for d in db.demos()}
        originals = originals_from_demos(demos.values())
        try:
            object_ids = learn_task(demos).object_ids() if demos else {}
        except TaskError as err:
            result.warnings.append(f"no object IDs: {err}")
    report = {"scenario": scenario.source, "frames": args.frames,
              "table_height_m": result.table_height,
              "objects": [o.to_dict() for o in result.objects],
              "warnings": result.warnings, "seconds": result.seconds}
    boxes = []
    if originals:
        identification = identify(result.objects, originals, frame=frame, table_z=result.table_height)
        report["identification"] = identification.to_dict()
        report["identification"]["ids"] = {name: object_ids.get(name, []) for name in identification.parts}
        for name, obj in identification.parts.items():
            boxes.append((name, obj.position, obj.yaw, obj.size, "lime"))
        for obj in identification.obstacles:
            boxes.append((f"obstacle ({obj.label})", obj.position, obj.yaw, obj.size, "red"))
    else:
        boxes = [(o.label, o.position, o.yaw, o.size, "yellow") for o in result.objects]
    png = draw_boxes(frame.color, frame.camera, boxes, args.png,
                     title=f"{len(result.objects)} objects on the table")
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"table at z = {result.table_height:.4f} m; {len(result.objects)} objects "
          f"({1000 * sum(result.seconds.values()):.0f} ms)")
    print(f"{'object':<10} {'x m':>8} {'y m':>8} {'z m':>7} {'yaw deg':>8} {'measured mm':>14}  identity")
    for measured in result.objects:
        obj, identity = measured, ""
        if originals:
            match = [(n, o) for n, o in identification.parts.items() if o.label == measured.label]
            identity, obj = match[0] if match else ("obstacle", measured)
            if identity in object_ids:
                identity += f" ({', '.join(object_ids[identity])})"
        size = "x".join(f"{1000 * v:.0f}" for v in measured.size)
        flag = f"  (uncertain: {', '.join(obj.uncertain)})" if obj.uncertain else \
            "" if obj.measured_in_colour else "  (depth alone: no colour contrast)"
        print(f"{obj.label:<10} {obj.position[0]:8.4f} {obj.position[1]:8.4f} {obj.position[2]:7.4f} "
              f"{np.degrees(obj.yaw):8.2f} {size:>18}  {identity}{flag}")
    if originals and identification.missing:
        print(f"not found: {', '.join(identification.missing)}")
    for warning in result.warnings:
        print(f"warning: {warning}")
    print(f"wrote {png}")
    return 0


def _existing_database(path):
    from lfd.database import DatabaseError, RobotDatabase

    if not Path(path).exists():
        raise DatabaseError(f"{path}: no robot database there; record demos with "
                            f"'lfd demo record --db {path} --count 9 --seed 0' or give --db")
    return RobotDatabase(path)


def _learned_task(db):
    """(task, demos by id) from every demo in the database."""
    from lfd.task import learn_task

    demos = {d.id: db.demo(d.id) for d in db.demos()}
    return learn_task(demos), demos


def _task_show(args) -> int:
    from lfd.learning_report import learning_report

    with _existing_database(args.db) as db:
        task, demos = _learned_task(db)
    if args.report:
        path = learning_report(task, demos, args.report)
    if args.json:
        print(json.dumps(task.to_dict(), indent=2))
        return 0
    print(f"learned from {len(task.demos)} demos: {len(task.subtasks)} subtasks")
    print(f"{'#':>2} {'subtask':<8} {'arm':<6} {'pick (ID)':<32} {'place (ID)':<28} {'relation':<8} after")
    for k, s in enumerate(task.subtasks, start=1):
        print(f"{k:>2} {s.key:<8} {s.arm:<6} {s.pick + ' (' + s.pick_id + ')':<32} "
              f"{s.place + ' (' + s.place_id + ')':<28} {s.relation:<8} {', '.join(s.depends_on) or '-'}")
    print("action boundaries (s): start arm moving / object grasp / object release / stop arm moving")
    for segments in task.demos:
        cells = []
        for label in segments.labels:
            t = [segments.times[getattr(label.subtask, a)] for a in ("start", "grasp", "release", "stop")]
            cells.append(f"{label.subtask.key} " + "/".join(f"{v:.2f}" for v in t))
        print(f"  demo {segments.demo_id:>3} ({segments.teacher}): " + "; ".join(cells))
        for note in segments.notes:
            print(f"    note: {note}")
    for demo_id, reason in task.disagreeing.items():
        print(f"left out: demo {demo_id}: {reason}")
    if args.report:
        print(f"wrote {path}")
    return 0


def _learn(args) -> int:
    from lfd.learning import LearningParameters, learn_paths, store_model
    from lfd.learning_report import learning_report

    gaussians = args.gaussians if args.gaussians == "bic" else _integer("--gaussians", args.gaussians)
    parameters = LearningParameters(n_components=gaussians, n_selected=args.select, w1=args.w1,
                                    random_state=args.seed)
    with _existing_database(args.db) as db:
        start = time.perf_counter()
        task, demos = _learned_task(db)
        print(f"segmented {len(demos)} demos: {len(task.subtasks)} subtasks "
              f"({', '.join(task.order)}); {len(task.demos)} agree", file=sys.stderr)
        model = learn_paths(task, parameters)
        seconds = time.perf_counter() - start
        model.model_id = store_model(db, model)
    path = learning_report(task, demos, args.report, model)
    print(f"model {model.model_id}: learned in {seconds:.1f} s")
    _print_model(model)
    print(f"wrote {path}")
    return 0


def _integer(flag: str, text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{flag} {text}: give a whole number or 'bic'") from None


def _print_model(model) -> None:
    print(f"{'subtask':<8} {'arm':<6} {'Gaussians':>9} {'points':>6} {'ee.on':>6} {'ee.off':>6}  "
          f"selected demos a | b | c")
    for m in model.subtasks.values():
        picks = " | ".join(",".join(map(str, m.selected[s])) for s in ("a", "b", "c"))
        print(f"{m.key:<8} {m.arm:<6} {m.gmm.n_components:>9} {m.n_steps:>6} {m.ee_on:>6} {m.ee_off:>6}  {picks}")


def _model_show(args) -> int:
    from lfd.learning import load_model

    with _existing_database(args.db) as db:
        model = load_model(db)
    if args.json:
        print(json.dumps({"id": model.model_id, "demo_ids": model.demo_ids,
                          "parameters": model.parameters.to_dict(), "task": model.task.to_dict(),
                          "subtasks": [m.to_dict() for m in model.subtasks.values()]}))
        return 0
    print(f"model {model.model_id} from demos {', '.join(map(str, model.demo_ids))}: "
          f"{model.parameters.to_dict()}")
    _print_model(model)
    return 0


def _adapt(args) -> int:
    from lfd.adaptation import adapt_subtask
    from lfd.learning_report import adaptation_report
    from workcell import arm_kinematics

    start = time.perf_counter()
    model, scenario, scene, order = _model_and_scene(args)
    perceived = time.perf_counter() - start
    parts, obstacles = scene.parts, scene.obstacles
    shoulders = {arm: k.shoulder_position() for arm, k in arm_kinematics(scenario.models).items()}
    adapted, rows = [], []
    start = time.perf_counter()
    for key in order:
        subtask = model.task.subtask(key)
        result = adapt_subtask(model[key], subtask, parts, obstacles, shoulder=shoulders[subtask.arm])
        adapted.append(result)
        rows.append({"key": key, "arm": subtask.arm, "pick": subtask.pick, "place": subtask.place,
                     "moved": result.moved, "lifted_mm": {str(k): 1000 * v for k, v in result.lifted.items()},
                     "clearance_m": None if not np.isfinite(result.clearance) else result.clearance,
                     **result.errors()})
    seconds = time.perf_counter() - start
    path = adaptation_report(model, adapted, parts, obstacles, args.report)
    out = {"scenario": scenario.source, "model_id": model.model_id, "order": order,
           "obstacles": len(obstacles), "perception_s": perceived, "adaptation_s": seconds,
           "subtasks": rows, "report": str(path)}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{scenario.source}: {len(parts)} parts, {len(obstacles)} obstacles; order {', '.join(order)}")
    print(f"{'subtask':<8} {'moved':>5} {'lifted':>6}  {'grasp mm/deg':>14}  {'release mm/deg':>14}  clearance")
    for row in rows:
        clearance = "-" if row["clearance_m"] is None else f"{1000 * row['clearance_m']:.0f} mm"
        print(f"{row['key']:<8} {sum(len(v) for v in row['moved'].values()):>5} {len(row['lifted_mm']):>6}  "
              f"{row['grasp_error_mm']:6.2f} / {row['grasp_error_deg']:5.2f}  "
              f"{row['release_error_mm']:6.2f} / {row['release_error_deg']:5.2f}  {clearance}")
    print(f"adapted in {1000 * seconds:.0f} ms; wrote {path}")
    return 0


def _stored_or_new_model(db):
    """The newest stored model, or (when there is none) one learned now with the defaults."""
    from lfd.learning import LearningError, learn_paths, load_model, store_model

    try:
        return load_model(db)
    except LearningError as err:
        print(f"{err}: learning one with the defaults now", file=sys.stderr)
        task, _ = _learned_task(db)
        model = learn_paths(task)
        model.model_id = store_model(db, model)
        return model


def _chosen_order(model, sequence: str | None) -> list:
    from lfd.sequences import check_order, parse_order

    return model.task.order if sequence is None else check_order(model.task, parse_order(model.task, sequence))


def _model_and_scene(args):
    """(model, scenario, lfd.online.PerceivedScene, order) for adapt and plan."""
    from lfd.identification import originals_from_demos
    from lfd.online import perceive_scene
    from workcell import load_scenario

    scenario = load_scenario(args.scenario)
    with _existing_database(args.db) as db:
        demos = [db.demo(d.id) for d in db.demos()]
        model = _stored_or_new_model(db)
    order = _chosen_order(model, args.sequence)
    return model, scenario, perceive_scene(scenario, originals_from_demos(demos), args.frames), order


def _plan(args) -> int:
    from lfd.online import plan_order, verdict_lines
    from verify.report import write_plan_reports
    from workcell import arm_kinematics

    model, scenario, scene, order = _model_and_scene(args)
    kinematics = arm_kinematics(scenario.models)
    print(f"{len(scene.parts)} parts, {len(scene.obstacles)} obstacles; planning and verifying "
          f"{', '.join(order)} ...", file=sys.stderr)
    plan, _ = plan_order(model, scenario, scene, order, kinematics)
    paths = write_plan_reports(plan, scenario, kinematics, Path(args.out))
    print("\n".join(verdict_lines(plan)))
    print(f"{'PASSED' if plan.passed else 'FAILED'}: wrote {', '.join(str(p) for p in paths)}"
          + ("; run 'lfd execute --out " + str(args.out) + "'" if plan.passed else "; nothing may be executed"))
    return 0 if plan.passed else 1


def _execute(args) -> int:
    from lfd.online import execute_plan, execution_line
    from verify.plan import NotVerifiedError
    from verify.report import append_execution, load_plan, write_json
    from workcell import load_scenario

    out = Path(args.out)
    report_path = out / "verification.json"
    if not report_path.exists() or not (out / "plan.npz").exists():
        raise ValueError(f"{out}: no verified plan there; run 'lfd plan --out {out}' first")
    report = json.loads(report_path.read_text())
    plan, source = load_plan(out / "plan.npz")
    if not report.get("passed") or not plan.passed:
        raise NotVerifiedError(f"{report_path}: verification did not pass; the plan may not be executed")
    outcome = execute_plan(load_scenario(source), plan, after_subtask=lambda done, _: print(execution_line(done)) or True)
    report["execution"] = outcome.to_dict()
    write_json(report, report_path)
    for t, a, b in outcome.collisions[:5]:
        print(f"unintended contact at {t:.2f} s: {a} / {b}", file=sys.stderr)
    print(f"wrote {report_path} and {append_execution(out / 'report.html', report['execution'])}")
    return 0


def _print_sequences(task, sequences, heading: str) -> None:
    print(heading)
    for info in sequences:
        picks = ", ".join(f"{key} ({task.subtask(key).pick})" for key in info.order)
        rating = "not rated"
        if info.feedback:
            latest = info.feedback[-1]
            rating = f"{'positive' if latest.positive else 'negative'} {latest.created}"
            rating += f" ({latest.comment})" if latest.comment else ""
        print(f"  {info.id:>3}  {info.source:<9} {picks}  [{rating}]")


def _sequence(args) -> int:
    from lfd.sequences import SequenceLibrary

    with _existing_database(args.db) as db:
        task, _ = _learned_task(db)
        library = SequenceLibrary(db, task)
        if args.sequence_command == "list":
            shown = library.all() if args.all else library.offered()
            heading = "all stored orders (oldest first):" if args.all else "orders on offer:"
        elif args.sequence_command == "suggest":
            shown = [library.suggest(args.order)]
            heading = "stored the suggested order:" if shown[0].source == "suggested" else \
                "that is the learned order:"
        else:
            shown = [library.feedback(args.id, args.positive, args.comment)]
            heading = f"recorded {'positive' if args.positive else 'negative'} feedback:"
    if args.json:
        print(json.dumps([s.to_dict() for s in shown], indent=2))
        return 0
    _print_sequences(task, shown, heading)
    if args.sequence_command == "list" and not shown:
        print("  none: every stored order was rated negative; suggest one with 'lfd sequence suggest'")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lfd", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    from lfd.database import default_database_path
    from lfd.run import DEFAULT_WORKING_SCENARIO

    db_help = f"robot database (default: {default_database_path()}; set LFD_DB to change)"
    run = commands.add_parser("run", help="the whole collaborative assembly: demos, learning, the changed "
                                          "scene, your choice of order, verification, execution, feedback")
    run.add_argument("--scenario", default=None, help=f"the changed scene to work in (default: "
                                                      f"{DEFAULT_WORKING_SCENARIO})")
    run.add_argument("--demo-scenario", default=None, help=f"the scene of the demos (default: {DEFAULT_SCENARIO})")
    run.add_argument("--db", default=default_database_path(), help=db_help)
    run.add_argument("--out", default="out", help="folder for the reports (default: out)")
    run.add_argument("--seed", type=int, default=0, help="seeds the demos and learning (default 0)")
    run.add_argument("--sequence", default=None, help="the order to run (subtask keys or part names)")
    run.add_argument("--yes", action="store_true", help="answer every question automatically: the learned "
                                                        "order, execute, go on, feedback from the result")
    run.add_argument("--demos", type=int, default=9, help="demos to have in the database (default 9)")
    run.add_argument("--workers", type=int, default=0, help="processes recording demos (default: up to 2)")
    run.add_argument("--frames", type=int, default=DEFAULT_FRAMES,
                     help=f"depth frames to filter (default {DEFAULT_FRAMES})")
    run.set_defaults(func=_run)
    evaluation = commands.add_parser("evaluate", help="plan, verify and execute the learned task in many "
                                                      "randomised scenes; success rate and collisions")
    evaluation.add_argument("--scenes", type=int, required=True, help="how many scenes")
    evaluation.add_argument("--seed", type=int, default=0, help="seeds the scenes (default 0)")
    evaluation.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    evaluation.add_argument("--ray", default=None, metavar="ADDRESS",
                            help="run the scenes on this Ray cluster ('auto', 'ray://host:10001', 'host:6379')")
    evaluation.add_argument("--out", required=True, help="folder for evaluation.json and evaluation.html")
    evaluation.add_argument("--db", default=default_database_path(), help=db_help)
    evaluation.add_argument("--scenario", default=None,
                            help=f"the scene to randomise (default: {DEFAULT_SCENARIO}, the demos' scene)")
    evaluation.set_defaults(func=_evaluate)

    scene = commands.add_parser("scene", help="the simulated workcell").add_subparsers(
        dest="scene_command", required=True)
    show = scene.add_parser("show", help="write a self-contained meshcat page of the scene")
    show.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
    show.add_argument("--html", required=True, help="output HTML file")
    show.add_argument("--png", default=None, help="also render the cell and the head camera to PNG")
    show.set_defaults(func=_scene_show)

    sim = commands.add_parser("sim", help="run motions in the simulator").add_subparsers(
        dest="sim_command", required=True)
    pick = sim.add_parser("pick-place", help="a scripted pick-and-place of one part to its goal")
    pick.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
    pick.add_argument("--part", default="black_part", help="which part (default: black_part)")
    pick.add_argument("--out", default="out", help="output folder (default: out)")
    pick.set_defaults(func=_sim_pick_place)

    demo = commands.add_parser("demo", help="kinesthetic demonstrations").add_subparsers(
        dest="demo_command", required=True)
    record = demo.add_parser("record", help="record simulated demos by the teachers in turn")
    record.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
    record.add_argument("--db", default=default_database_path(), help=db_help)
    record.add_argument("--count", type=int, required=True, help="how many demos")
    record.add_argument("--seed", type=int, required=True, help="seeds the whole session")
    record.add_argument("--workers", type=int, default=1, help="processes (default: 1)")
    record.set_defaults(func=_demo_record)
    listing = demo.add_parser("list", help="the demos in the database")
    listing.add_argument("--db", default=default_database_path(), help=db_help)
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(func=_demo_list)
    export = demo.add_parser("export", help="write one demo to a file (docs/demo_format.md)")
    export.add_argument("--db", default=default_database_path(), help=db_help)
    export.add_argument("id", type=int)
    export.add_argument("out")
    export.set_defaults(func=_demo_export)
    importing = demo.add_parser("import", help="bring a demo file into the database")
    importing.add_argument("--db", default=default_database_path(), help=db_help)
    importing.add_argument("--scenario", default=None,
                           help="the cell whose kinematics the demo must match (default scenario)")
    importing.add_argument("file")
    importing.set_defaults(func=_demo_import)

    perceive = commands.add_parser("perceive", help="find and identify the objects on the table")
    perceive.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
    perceive.add_argument("--db", default=default_database_path(),
                          help=db_help + "; its demos' objects are the originals to identify")
    perceive.add_argument("--json", action="store_true")
    perceive.add_argument("--png", default="out/perception.png", help="the image with the detections")
    perceive.add_argument("--frames", type=int, default=DEFAULT_FRAMES,
                          help=f"depth frames to filter (median; default {DEFAULT_FRAMES} = 0.3 s at 30 Hz)")
    perceive.set_defaults(func=_perceive)

    task = commands.add_parser("task", help="the task learned from the demos").add_subparsers(
        dest="task_command", required=True)
    task_show = task.add_parser("show", help="segment the demos and show the learned sequence")
    task_show.add_argument("--db", default=default_database_path(), help=db_help)
    task_show.add_argument("--json", action="store_true")
    task_show.add_argument("--report", default=None, help="write the learning report (HTML) here")
    task_show.set_defaults(func=_task_show)

    learn = commands.add_parser("learn", help="segment, label, select similar demos and learn the paths")
    learn.add_argument("--db", default=default_database_path(), help=db_help)
    learn.add_argument("--gaussians", default="20", help="Gaussians per subtask, or 'bic' (default 20)")
    learn.add_argument("--select", type=int, default=5, help="demos selected per sub-path, Ds (default 5)")
    learn.add_argument("--w1", type=float, default=0.5, help="weight of the path distance (default 0.5)")
    learn.add_argument("--seed", type=int, default=0, help="seeds EM (default 0)")
    learn.add_argument("--report", default="out/learning.html", help="the learning report (HTML)")
    learn.set_defaults(func=_learn)
    model = commands.add_parser("model", help="the learned model").add_subparsers(dest="model_command", required=True)
    model_show = model.add_parser("show", help="the newest learned model")
    model_show.add_argument("--db", default=default_database_path(), help=db_help)
    model_show.add_argument("--json", action="store_true")
    model_show.set_defaults(func=_model_show)

    adapt = commands.add_parser("adapt", help="adapt the learned paths to the perceived scene")
    adapt.add_argument("--json", action="store_true")
    adapt.add_argument("--report", default="out/adaptation.html", help="the adaptation report (HTML)")
    adapt.set_defaults(func=_adapt)
    plan = commands.add_parser("plan", help="adapt, turn into joint trajectories and verify before execution")
    plan.add_argument("--out", required=True, help="folder for verification.json, report.html, preview.html")
    plan.set_defaults(func=_plan)
    for sub in (adapt, plan):  # both perceive a scene and adapt the stored model to it
        sub.add_argument("--db", default=default_database_path(), help=db_help)
        sub.add_argument("--scenario", default=None, help=f"scenario YAML (default: {DEFAULT_SCENARIO})")
        sub.add_argument("--sequence", default=None, help="an order of the subtasks (default: the learned one)")
        sub.add_argument("--frames", type=int, default=DEFAULT_FRAMES,
                         help=f"depth frames to filter (default {DEFAULT_FRAMES})")
    execute = commands.add_parser("execute", help="run a verified plan in the simulator")
    execute.add_argument("--out", required=True, help="the folder 'lfd plan' wrote")
    execute.set_defaults(func=_execute)

    sequence = commands.add_parser("sequence", help="orders of the subtasks and their feedback").add_subparsers(
        dest="sequence_command", required=True)
    seq_list = sequence.add_parser("list", help="the orders on offer (positive feedback, newest first)")
    seq_list.add_argument("--all", action="store_true", help="every stored order with its rating")
    suggest = sequence.add_parser("suggest", help="check and store another order of the subtasks")
    suggest.add_argument("order", help="comma-separated subtask keys (right_1), pick IDs (right_pick_1) "
                                       "or part names (black_part)")
    feedback = sequence.add_parser("feedback", help="rate an order after it ran")
    feedback.add_argument("id", type=int, help="the order's id (from 'lfd sequence list')")
    rating = feedback.add_mutually_exclusive_group(required=True)
    rating.add_argument("--positive", dest="positive", action="store_true")
    rating.add_argument("--negative", dest="positive", action="store_false")
    feedback.add_argument("--comment", default="", help="what went well or wrong")
    for sub in (seq_list, suggest, feedback):
        sub.add_argument("--db", default=default_database_path(), help=db_help)
        sub.add_argument("--json", action="store_true")
        sub.set_defaults(func=_sequence)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from lfd.adaptation import AdaptationError
    from lfd.database import DatabaseError
    from lfd.learning import LearningError
    from lfd.sequences import SequenceError
    from lfd.task import TaskError
    from verify.plan import NotVerifiedError
    from verify.trajectory import PlanningError
    from workcell.kinematics import IKError
    from workcell.perception import PerceptionError
    from workcell.scenario import ScenarioError

    try:
        return args.func(args)
    except (ScenarioError, IKError, DatabaseError, PerceptionError, TaskError, LearningError, AdaptationError,
            SequenceError, PlanningError, NotVerifiedError, ValueError) as err:
        print(f"lfd: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
