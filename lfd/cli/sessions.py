"""``lfd run`` (the collaborative session) and ``lfd evaluate`` (many randomised scenes)."""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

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

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    from lfd.run import DEFAULT_WORKING_SCENARIO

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
    evaluation = command(commands, "evaluate", "plan, verify and execute the learned task in many randomised "
                                               "scenes; success rate and collisions", _evaluate)
    evaluation.add_argument("--scenes", type=at_least(1, 100_000), required=True, help="how many scenes")
    evaluation.add_argument("--seed", type=SEED, default=0, help="seeds the scenes (default 0)")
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
    from lfd.run import Collaborator, RunOptions, collaborative_run

    options = RunOptions(scenario=args.scenario, demo_scenario=args.demo_scenario, db=args.db, out=args.out,
                         seed=args.seed, sequence=args.sequence, yes=args.yes, demos=args.demos,
                         workers=args.workers, frames=args.frames)
    return collaborative_run(options, Collaborator(assume_yes=args.yes))


def _evaluate(args) -> int:
    from tqdm import tqdm

    from lfd.evaluation import evaluate, scene_jobs, summarise, write_evaluation
    from lfd.identification import originals_from_demos
    from lfd.learning import model_to_record, newest_or_learned_model
    from workcell import load_scenario

    with existing_database(args.db) as db:
        model = newest_or_learned_model(db, say=lambda text: print(text, file=sys.stderr))
        originals = [o.to_dict() for o in originals_from_demos(db.demo(d.id) for d in db.demos())]
    base = load_scenario(args.scenario)
    jobs = scene_jobs(base, model.task, args.scenes, args.seed)
    where = f"on Ray at {args.ray}" if args.ray else f"{args.workers} worker(s)"
    print(f"model {model.model_id}: {args.scenes} randomised scenes of {base.source}, seed {args.seed}, {where}",
          file=sys.stderr)
    start = time.perf_counter()
    with tqdm(total=len(jobs), desc="scenes", unit="scene", file=sys.stderr) as progress:
        records = evaluate(model_to_record(model), originals, jobs, args.workers, args.ray,
                           _progress(progress), ray_token_file=args.ray_token)
    summary = summarise(records, time.perf_counter() - start, args.workers, args.ray)
    paths = write_evaluation(summary, records, Path(args.out), _command_line(args))
    print(f"success rate {100 * summary['success_rate']:.1f}% ({summary['outcomes']['success']}/{len(records)}); "
          f"{summary['collisions_executed']} executed motions collided; "
          + ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v and k != "success"))
    print(f"{summary['scenes_per_minute']:.1f} scenes per minute; wrote {', '.join(str(p) for p in paths)}")
    return 0 if summary["collisions_executed"] == 0 else 1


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


def _command_line(args) -> str:
    """The command that reproduces this evaluation."""
    return (f"lfd evaluate --scenes {args.scenes} --seed {args.seed} --workers {args.workers}"
            + (f" --ray {shlex.quote(args.ray)}" if args.ray else "")
            + (f" --ray-token {shlex.quote(args.ray_token)}" if args.ray_token else "")
            + (f" --scenario {shlex.quote(str(args.scenario))}" if args.scenario else "")
            + f" --out {shlex.quote(str(args.out))}")
