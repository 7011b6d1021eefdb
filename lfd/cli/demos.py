"""``lfd demo``: record, list, export and import kinesthetic demonstrations."""

from __future__ import annotations

import json
import sys

from lfd.cli._common import add_db, add_json, add_scenario, at_least, command

__all__ = ["add_commands"]


def add_commands(commands) -> None:
    demo = commands.add_parser("demo", help="kinesthetic demonstrations").add_subparsers(
        dest="demo_command", required=True)
    record = command(demo, "record", "record simulated demos by the teachers in turn", _record)
    add_scenario(record)
    add_db(record)
    record.add_argument("--count", type=at_least(1), required=True, help="how many demos")
    record.add_argument("--seed", type=at_least(0), required=True, help="seeds the whole session")
    record.add_argument("--workers", type=at_least(1), default=1, help="processes (default: 1)")
    listing = command(demo, "list", "the demos in the database", _list)
    add_db(listing)
    add_json(listing)
    export = command(demo, "export", "write one demo to a file (docs/demo_format.md)", _export)
    add_db(export)
    export.add_argument("id", type=int)
    export.add_argument("out")
    importing = command(demo, "import", "bring a demo file into the database", _import)
    add_db(importing)
    add_scenario(importing, what="the cell whose kinematics the demo must match")
    importing.add_argument("file")


def _record(args) -> int:
    from tqdm import tqdm

    from lfd.database import RobotDatabase
    from lfd.recording import record_demos
    from workcell import load_scenario

    scenario = load_scenario(args.scenario)
    with RobotDatabase(args.db) as db, tqdm(total=args.count, desc="recording demos", unit="demo",
                                            file=sys.stderr) as progress:
        def stored(demo_id, demo):
            progress.update(1)
            progress.write(f"demo {demo_id}: {demo.teacher}, {demo.duration:.1f} s, {len(demo.samples)} samples")

        record_demos(db, scenario, args.seed, range(args.count), args.workers, stored)
    return 0


def _list(args) -> int:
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


def _export(args) -> int:
    from lfd.database import RobotDatabase
    from lfd.demo import write_demo_file

    with RobotDatabase(args.db) as db:
        demo = db.demo(args.id)
    print(f"wrote {write_demo_file(demo, args.out)}")
    return 0


def _import(args) -> int:
    from lfd.database import RobotDatabase
    from lfd.demo import read_demo_file
    from workcell import arm_kinematics, load_scenario

    demo = read_demo_file(args.file, kinematics=arm_kinematics(load_scenario(args.scenario).models))
    with RobotDatabase(args.db) as db:
        demo_id = db.add_demo(demo, source=str(args.file), origin="imported")
    print(f"imported {args.file} as demo {demo_id} ({demo.teacher}, {len(demo.samples)} samples)")
    return 0
