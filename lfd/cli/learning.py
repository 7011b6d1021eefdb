"""``lfd task``, ``lfd learn``, ``lfd model`` and ``lfd sequence``: what is learned from the demos."""

from __future__ import annotations

import argparse
import json
import sys
import time

from lfd.cli._common import (
    ID,
    SEED,
    add_db,
    add_json,
    at_least,
    command,
    comment_text,
    existing_database,
    fraction,
    learned_task,
    output_file,
    shown,
)
from lfd.learning import LearningParameters, learn_paths, load_model, model_to_record, store_model
from lfd.learning_report import learning_report
from lfd.sequences import SequenceLibrary

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    task = commands.add_parser("task", help="the task learned from the demos").add_subparsers(
        dest="task_command", required=True)
    show = command(task, "show", "segment the demos and show the learned sequence", _task_show)
    add_db(show)
    add_json(show)
    show.add_argument("--report", type=output_file, default=None, help="write the learning report (HTML) here")
    learn = command(commands, "learn", "segment, label, select similar demos and learn the paths", _learn)
    add_db(learn)
    learn.add_argument("--gaussians", type=_gaussians, default=20, help="Gaussians per subtask, or 'bic' (default 20)")
    learn.add_argument("--select", type=at_least(1, 1000), default=5,
                       help="demos selected per sub-path, Ds (default 5)")
    learn.add_argument("--w1", type=fraction, default=0.5, help="weight of the path distance, in [0, 1] (default 0.5)")
    learn.add_argument("--seed", type=SEED, default=0, help="seeds EM (default 0)")
    learn.add_argument("--report", type=output_file, default="out/learning.html", help="the learning report (HTML)")
    model = commands.add_parser("model", help="the learned model").add_subparsers(dest="model_command", required=True)
    model_show = command(model, "show", "the newest learned model", _model_show)
    add_db(model_show)
    add_json(model_show)
    sequence = commands.add_parser("sequence", help="orders of the subtasks and their feedback").add_subparsers(
        dest="sequence_command", required=True)
    listing = command(sequence, "list", "the orders on offer (positive feedback, newest first)", _sequence_list)
    listing.add_argument("--all", action="store_true", help="every stored order with its rating")
    suggest = command(sequence, "suggest", "check and store another order of the subtasks", _sequence_suggest)
    suggest.add_argument("order", help="comma-separated subtask keys (right_1), pick IDs (right_pick_1) "
                                       "or part names (black_part)")
    feedback = command(sequence, "feedback", "rate an order after it ran", _sequence_feedback)
    feedback.add_argument("id", type=ID, help="the order's id (from 'lfd sequence list')")
    rating = feedback.add_mutually_exclusive_group(required=True)
    rating.add_argument("--positive", dest="positive", action="store_true")
    rating.add_argument("--negative", dest="positive", action="store_false")
    feedback.add_argument("--comment", type=comment_text, default="", help="what went well or wrong")
    for sub in (listing, suggest, feedback):
        add_db(sub)
        add_json(sub)


def _gaussians(text: str):
    """'bic', or a whole number of Gaussians of at least 5 (see lfd.learning.learn_paths)."""
    if text == "bic":
        return text
    try:
        return at_least(5, 1000)(text)
    except argparse.ArgumentTypeError as err:
        raise argparse.ArgumentTypeError(f"{err}; give a whole number of at least 5 (one for each stop at the "
                                         f"grasp and release and the moves between) or 'bic'") from None


def _task_show(args) -> int:
    with existing_database(args.db, read_only=True) as db:
        task, demos = learned_task(db)
    path = learning_report(task, demos, args.report) if args.report else None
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
        print(f"  demo {segments.demo_id:>3} ({shown(segments.teacher)}): " + "; ".join(cells))
        for note in segments.notes:
            print(f"    note: {shown(note)}")
    for demo_id, reason in task.disagreeing.items():
        print(f"left out: demo {demo_id}: {shown(reason)}")
    if path:
        print(f"wrote {path}")
    return 0


def _learn(args) -> int:
    parameters = LearningParameters(n_components=args.gaussians, n_selected=args.select, w1=args.w1,
                                    random_state=args.seed)
    with existing_database(args.db) as db:
        start = time.perf_counter()
        task, demos = learned_task(db)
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


def _print_model(model) -> None:
    print(f"{'subtask':<8} {'arm':<6} {'Gaussians':>9} {'points':>6} {'ee.on':>6} {'ee.off':>6}  "
          f"selected demos a | b | c")
    for m in model.subtasks.values():
        picks = " | ".join(",".join(map(str, m.selected[s])) for s in ("a", "b", "c"))
        print(f"{m.key:<8} {m.arm:<6} {m.gmm.n_components:>9} {m.n_steps:>6} {m.ee_on:>6} {m.ee_off:>6}  {picks}")


def _model_show(args) -> int:
    with existing_database(args.db, read_only=True) as db:
        model = load_model(db)
    if args.json:
        record = model_to_record(model)
        print(json.dumps({"id": record["id"], "demo_ids": record["demo_ids"], "parameters": record["parameters"],
                          "task": record["task"], "subtasks": record["subtasks"], "stale": model.stale}))
        return 0
    print(f"model {model.model_id} from demos {', '.join(map(str, model.demo_ids))}: "
          f"{model.parameters.to_dict()}")
    if model.stale:
        print(f"STALE: {shown(model.stale)}; 'lfd learn' learns a current one ('lfd run' and 'lfd plan' do so "
              f"by themselves)")
    _print_model(model)
    return 0


def _library(db):
    task, _ = learned_task(db)
    return task, SequenceLibrary(db, task)


def _sequence_list(args) -> int:
    with existing_database(args.db, read_only=True) as db:
        task, library = _library(db)
        orders = library.all() if args.all else library.offered()
    heading = "all stored orders (oldest first):" if args.all else "orders on offer:"
    _print_sequences(args, task, orders, heading)
    if not args.json and not orders:
        print("  none: every stored order was rated negative; suggest one with 'lfd sequence suggest'")
    return 0


def _sequence_suggest(args) -> int:
    with existing_database(args.db) as db:
        task, library = _library(db)
        stored = library.suggest(args.order)
    heading = "stored the suggested order:" if stored.source == "suggested" else "that is the learned order:"
    _print_sequences(args, task, [stored], heading)
    return 0


def _sequence_feedback(args) -> int:
    with existing_database(args.db) as db:
        task, library = _library(db)
        rated = library.feedback(args.id, args.positive, args.comment)
    _print_sequences(args, task, [rated], f"recorded {'positive' if args.positive else 'negative'} feedback:")
    return 0


def _print_sequences(args, task, sequences, heading: str) -> None:
    if args.json:
        print(json.dumps([s.to_dict() for s in sequences], indent=2))
        return
    print(heading)
    for info in sequences:
        picks = ", ".join(f"{key} ({task.subtask(key).pick})" for key in info.order)
        rating = "not rated"
        if info.feedback:
            latest = info.feedback[-1]
            rating = f"{'positive' if latest.positive else 'negative'} {latest.created}"
            rating += f" ({shown(latest.comment)})" if latest.comment else ""
        number = "-" if info.id is None else info.id
        print(f"  {number:>3}  {info.source:<9} {picks}  [{rating}]")
