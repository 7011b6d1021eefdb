"""``lfd demo``: record, list, export, import, delete, disable and enable demonstrations."""

from __future__ import annotations

import json
import sys

from lfd.cli._common import (
    ID,
    WORKERS,
    add_db,
    add_json,
    add_scenario,
    at_least,
    command,
    existing_database,
    output_file,
    shown,
)

__all__ = ["add_commands"]

MAX_COUNT = 1000


def add_commands(commands) -> None:
    demo = commands.add_parser("demo", help="kinesthetic demonstrations").add_subparsers(
        dest="demo_command", required=True)
    record = command(demo, "record", "record simulated demos by the teachers in turn", _record)
    add_scenario(record)
    add_db(record)
    record.add_argument("--count", type=at_least(1, MAX_COUNT), required=True, help="how many demos")
    record.add_argument("--seed", type=at_least(0, 2**32 - 1), required=True, help="seeds the whole session")
    record.add_argument("--workers", type=WORKERS, default=1, help="processes (default: 1)")
    listing = command(demo, "list", "the demos in the database and their state (enabled or disabled)", _list)
    add_db(listing)
    add_json(listing)
    export = command(demo, "export", "write one demo to a file (docs/demo_format.md)", _export)
    add_db(export)
    export.add_argument("id", type=ID)
    export.add_argument("out", type=output_file)
    importing = command(demo, "import", "bring a demo file into the database", _import)
    add_db(importing)
    add_scenario(importing, what="the cell whose kinematics and catalogue the demo must match")
    importing.add_argument("file")
    for name, func, text in (
            ("delete", _delete, "delete demos; models learned from them become stale"),
            ("disable", _disable, "keep demos but leave them out of learning; models learned from them "
                                  "become stale"),
            ("enable", _enable, "use disabled demos for learning again")):
        sub = command(demo, name, text, func)
        add_db(sub)
        sub.add_argument("ids", type=ID, nargs="+", metavar="ID", help="demo ids (from 'lfd demo list')")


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
    with existing_database(args.db, read_only=True) as db:
        demos = db.demos(include_disabled=True)
    if args.json:
        print(json.dumps([d.to_dict() for d in demos], indent=2))
        return 0
    if not demos:
        print(f"{shown(args.db)}: no demos; record some with 'lfd demo record --count 9 --seed 0'")
        return 0
    print(f"{'id':>4} {'teacher':<10} {'seed':>10} {'origin':<10} {'samples':>8} {'duration s':>10}  state")
    for d in demos:
        seed = "-" if d.seed is None else str(d.seed)
        print(f"{d.id:>4} {shown(d.teacher)[:40]:<10} {seed:>10} {shown(d.origin)[:10]:<10} {d.n_samples:>8} "
              f"{d.duration_s:>10.1f}  {d.state}")
    return 0


def _export(args) -> int:
    from lfd.demo import write_demo_file

    with existing_database(args.db, read_only=True) as db:
        demo = db.demo(args.id)
    print(f"wrote {shown(write_demo_file(demo, args.out))}")
    return 0


def _import(args) -> int:
    from lfd.database import DuplicateDemoError, RobotDatabase
    from lfd.demo import read_demo_file
    from workcell import arm_kinematics, load_scenario

    scenario = load_scenario(args.scenario)
    demo = read_demo_file(args.file, kinematics=arm_kinematics(scenario.models), assembly=scenario.assembly)
    with RobotDatabase(args.db) as db:
        try:
            demo_id = db.add_demo(demo, source=str(args.file), origin="imported", unique=True)
        except DuplicateDemoError as err:
            raise DuplicateDemoError(f"{args.file}: {err}", err.demo_id) from err
    print(f"imported {shown(args.file)} as demo {demo_id} ({shown(demo.teacher)}, {len(demo.samples)} samples)")
    return 0


def _stale_line(models: list) -> str:
    if not models:
        return ""
    return (f"; model {', '.join(map(str, models))} {'is' if len(models) == 1 else 'are'} stale now "
            f"(learn again: 'lfd learn')")


def _delete(args) -> int:
    with existing_database(args.db) as db:
        stale = db.delete_demos(args.ids)
    print(f"deleted demo {', '.join(map(str, args.ids))}{_stale_line(stale)}")
    return 0


def _disable(args) -> int:
    with existing_database(args.db) as db:
        stale = db.set_demos_enabled(args.ids, enabled=False)
    print(f"disabled demo {', '.join(map(str, args.ids))}: kept, left out of learning{_stale_line(stale)}")
    return 0


def _enable(args) -> int:
    with existing_database(args.db) as db:
        db.set_demos_enabled(args.ids, enabled=True)
    print(f"enabled demo {', '.join(map(str, args.ids))}: learning uses it again")
    return 0
