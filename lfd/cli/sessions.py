"""``lfd run`` (the collaborative session) and ``lfd evaluate`` (many randomised scenes)."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from lfd.adaptation import LIFT_RULES
from lfd.cli._camera_bags import add_bag, scene_bag
from lfd.cli._common import (
    DEFAULT_SCENARIO,
    SEED,
    WORKERS,
    add_db,
    add_frames,
    add_scenario,
    at_least,
    command,
    existing_database,
    output_folder,
)
from lfd.evaluation import evaluate, scene_jobs, summarise, write_evaluation
from lfd.identification import originals_from_demos
from lfd.learning import LearningParameters, learn_paths, model_to_record, newest_or_learned_model
from lfd.run import DEFAULT_WORKING_SCENARIO, RunOptions, TerminalDialogue, collaborative_run
from lfd.task import learn_task
from workcell import load_scenario
from workcell.errors import UserError
from workcell.scenes import DIFFICULTIES

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    run = command(commands, "run", "the whole collaborative assembly: demos, learning, the changed scene, your "
                                   "choice of order, verification, execution, feedback", _run)
    add_scenario(run, DEFAULT_WORKING_SCENARIO, "the changed scene to work in")
    run.add_argument("--demo-scenario", default=None, help=f"the scene of the demos (default: {DEFAULT_SCENARIO})")
    add_db(run)
    run.add_argument("--out", type=output_folder, default="out", help="folder for the reports (default: out)")
    run.add_argument("--seed", type=SEED, default=0, help="seeds the demos and learning (default 0)")
    run.add_argument("--sequence", default=None, help="the order to run (subtask keys or part names)")
    run.add_argument("--yes", action="store_true", help="answer every question automatically: the learned "
                                                        "order, execute, go on, feedback from the result")
    run.add_argument("--demos", type=at_least(1, 1000), default=9, help="demos to have in the database (default 9)")
    run.add_argument("--workers", type=at_least(0, 64), default=0,
                     help="processes recording demos (default: up to 2)")
    add_frames(run)
    add_bag(run)
    evaluation = command(commands, "evaluate", "plan, verify and execute the learned task in many randomised "
                                               "scenes; success rate and collisions", _evaluate)
    evaluation.add_argument("--scenes", type=at_least(1, 100_000), required=True, help="how many scenes")
    evaluation.add_argument("--seed", type=SEED, default=0, help="seeds the scenes (default 0)")
    evaluation.add_argument("--difficulty", choices=(*DIFFICULTIES, "extreme"), default="paper",
                            help="paper: parts moved up to 10 cm and turned up to 45 deg, up to two low tools "
                                 "kept 4 cm away; hard: moved up to 15 cm, turned any amount, up to three tools "
                                 "2-30 cm high, some across the carry paths, as close as 2.5 cm, every allowed "
                                 "order; cluttered: as hard with four to six tools up to 35 cm, one pair of tall ones making a "
                                 "narrow passage across a carry path; extreme: one impossible thing a scene (a tool on a goal or on a part, a "
                                 "part out of reach), to be refused with a reason (default: paper)")
    evaluation.add_argument("--only", type=_indices, default=None, metavar="I[,J...]",
                            help="evaluate just these scenes of the --scenes (reproduces them)")
    evaluation.add_argument("--demos", type=at_least(1, 1000), default=None, metavar="N",
                            help="learn from the first N demos only (in memory, not stored; default: the stored "
                                 "model, or all demos)")
    evaluation.add_argument("--teacher", default=None, metavar="NAME",
                            help="learn from this teacher's demos only (in memory, not stored)")
    evaluation.add_argument("--lift", choices=LIFT_RULES, default="clearance",
                            help="how the adaptation lifts the path over an obstacle: clearance (just over it by "
                                 "the safety distance) or paper (by the obstacle's height) (default: clearance)")
    evaluation.add_argument("--workers", type=WORKERS, default=1, help="processes (default 1)")
    evaluation.add_argument("--ray", default=None, metavar="ADDRESS",
                            help="run the scenes on this Ray cluster ('auto', 'ray://host:10001', 'host:6379', "
                                 "or 'local' for a new local instance)")
    evaluation.add_argument("--ray-token", default=None, metavar="FILE",
                            help="the Ray cluster's authentication token (default: what RAY_AUTH_TOKEN_PATH names, "
                                 "or ~/.ray/auth_token)")
    evaluation.add_argument("--out", type=output_folder, required=True,
                            help="folder for evaluation.json and evaluation.html")
    add_db(evaluation)
    add_scenario(evaluation, what="the scene to randomise (the demos' scene)")


def _run(args) -> int:
    bag = scene_bag(args)
    if bag is not None:  # a bad bag or calibration before demos are recorded
        bag.precheck(load_scenario(args.scenario or DEFAULT_WORKING_SCENARIO).models)
    options = RunOptions(scenario=args.scenario, demo_scenario=args.demo_scenario, db=args.db, out=args.out,
                         seed=args.seed, sequence=args.sequence, yes=args.yes, demos=args.demos,
                         workers=args.workers, frames=args.frames, bag=bag)
    return collaborative_run(options, TerminalDialogue(assume_yes=args.yes, sequence=args.sequence))


def _evaluate(args) -> int:
    with existing_database(args.db) as db:
        model, used = _evaluated_model(db, args)
        originals = [o.to_dict() for o in originals_from_demos(db.demo(d) for d in used)]
    base = load_scenario(args.scenario)
    jobs = scene_jobs(base, model.task, n_scenes=args.scenes, seed=args.seed, difficulty=args.difficulty,
                      only=args.only)
    out = Path(args.out)
    jobs = [replace(job, preview_dir=str(out / "scenes"), lift=args.lift) for job in jobs]
    where = f"on Ray at {args.ray}" if args.ray else f"{args.workers} worker(s)"
    print(f"model {model.model_id or '(learned now)'}: {len(jobs)} {args.difficulty} scenes of {base.source}, "
          f"seed {args.seed}, {where}", file=sys.stderr)
    start = time.perf_counter()
    with tqdm(total=len(jobs), desc="scenes", unit="scene", file=sys.stderr) as progress:
        records = evaluate(model_to_record(model), originals, jobs, workers=args.workers, ray_address=args.ray,
                           on_result=_progress(progress), ray_token_file=args.ray_token)
    summary = summarise(records, time.perf_counter() - start, args.workers, args.ray)
    summary["demo_set"] = {"demos": len(used), "demo_ids": list(used), "teacher": args.teacher}
    paths = write_evaluation(summary, records, out, _command_line(args), _command_line(args, scene="{index}"))
    if args.difficulty == "extreme":
        hazards = summary["hazards"]
        print(f"{hazards['refused_named']}/{hazards['scenes']} impossible scenes refused before execution with a "
              f"reason naming the part or the obstacle; {hazards['executed']} executed; "
              f"{summary['collisions_executed']} executed motions collided")
    else:
        print(f"success rate {100 * summary['success_rate']:.1f}% ({summary['outcomes']['success']}/{len(records)}); "
              f"{summary['collisions_executed']} executed motions collided; "
              + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v and k != "success")
              + (f"; {summary['behind_a_tool']} plans went behind a tool, where the camera cannot see (the "
                 f"collaborator looked)" if summary["behind_a_tool"] else ""))
    print(f"{summary['scenes_per_minute']:.1f} scenes per minute; wrote {', '.join(str(p) for p in paths)}")
    return 0 if summary["collisions_executed"] == 0 else 1


def _evaluated_model(db, args) -> tuple:
    """(model, demo ids): the stored model (learned now if stale) or, with --demos or
    --teacher, one learned now from those demos only, in memory."""
    demos = db.demos()
    if args.demos is None and args.teacher is None:
        model = newest_or_learned_model(db, say=lambda text: print(text, file=sys.stderr))
        return model, list(model.demo_ids)
    if args.teacher is not None:
        teachers = sorted({d.teacher for d in demos})
        demos = [d for d in demos if d.teacher == args.teacher]
        if not demos:
            raise UserError(f"--teacher {args.teacher}: no demos by that teacher in {db.path}; "
                            f"its teachers are {', '.join(teachers) or 'none'}")
    if args.demos is not None:
        if args.demos > len(demos):
            raise UserError(f"--demos {args.demos}: {db.path} has only {len(demos)} such demos; "
                            f"record more ('lfd demo record') or ask for fewer")
        demos = demos[:args.demos]
    ids = [d.id for d in demos]
    # Fewer demos than the selection takes (five): select them all.
    parameters = LearningParameters(n_selected=min(LearningParameters().n_selected, len(ids)))
    print(f"learning from demos {', '.join(map(str, ids))} (not stored; selecting {parameters.n_selected})",
          file=sys.stderr)
    model = learn_paths(learn_task({i: db.demo(i) for i in ids}), parameters)
    return model, ids


def _indices(text: str) -> list:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or min(values) < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give scene indices, as 3 or 3,17,42")
    return values


def _progress(progress):
    """A per-scene callback: the bar, the running success count, each failure's reason."""
    successes = [0]

    def finished(record):
        successes[0] += record["outcome"] == "success"
        progress.update(1)
        progress.set_postfix(success=f"{successes[0]}/{progress.n}")
        if record["outcome"] != "success":
            progress.write(f"scene {record['index']}: {record['outcome']}: {record['reason']}")

    return finished


def _command_line(args, scene: str | None = None) -> str:
    """The command that reproduces this evaluation (with ``scene``, just that scene)."""
    out = f"{args.out}/scene_{scene}" if scene is not None else str(args.out)
    return (f"lfd evaluate --difficulty {args.difficulty} --scenes {args.scenes} --seed {args.seed}"
            + (f" --only {scene}" if scene is not None else
               f" --only {','.join(map(str, args.only))}" if args.only else "")
            + (f" --demos {args.demos}" if args.demos else "")
            + (f" --teacher {shlex.quote(args.teacher)}" if args.teacher else "")
            + (f" --lift {args.lift}" if args.lift != "clearance" else "")
            + (f" --workers {args.workers}" if scene is None else "")
            + (f" --ray {shlex.quote(args.ray)}" if args.ray and scene is None else "")
            + (f" --ray-token {shlex.quote(args.ray_token)}" if args.ray_token and scene is None else "")
            + (f" --scenario {shlex.quote(str(args.scenario))}" if args.scenario else "")
            + (f" --db {shlex.quote(str(args.db))}" if scene is not None else "")
            + f" --out {shlex.quote(out)}")
