"""``lfd demo``: record, list, export, import, delete, disable and enable demonstrations."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tqdm import tqdm

from lfd.bags import (
    DEFAULT_IO_TOPIC,
    DEFAULT_JOINT_TOPIC,
    DEFAULT_PINS,
    DEFAULT_PREFIXES,
    RATE_HZ,
    bag_topics,
    demo_from_bag,
)
from lfd.cli._common import (
    ID,
    WORKERS,
    add_db,
    add_json,
    add_scenario,
    at_least,
    command,
    existing_database,
    joint_prefix,
    output_file,
    shown,
    teacher_name,
    topic_name,
)
from lfd.database import DuplicateDemoError, RobotDatabase
from lfd.demo import read_demo_file, write_demo_file
from lfd.recording import record_demos
from workcell import arm_kinematics, load_scenario
from workcell.ros2_types import MAX_PIN
from workcell.scenes import start_objects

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
    _add_import_bag(demo)
    for name, func, text in (
            ("delete", _delete, "delete demos; models learned from them become stale"),
            ("disable", _disable, "keep demos but leave them out of learning; models learned from them "
                                  "become stale"),
            ("enable", _enable, "use disabled demos for learning again")):
        sub = command(demo, name, text, func)
        add_db(sub)
        sub.add_argument("ids", type=ID, nargs="+", metavar="ID", help="demo ids (from 'lfd demo list')")


def _record(args) -> int:
    scenario = load_scenario(args.scenario)
    with RobotDatabase(args.db) as db, tqdm(total=args.count, desc="recording demos", unit="demo",
                                            file=sys.stderr) as progress:
        def stored(demo_id, demo):
            progress.update(1)
            progress.write(f"demo {demo_id}: {demo.teacher}, {demo.duration:.1f} s, {len(demo.samples)} samples")

        record_demos(db, scenario, seed=args.seed, indices=range(args.count), workers=args.workers, on_stored=stored)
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
    with existing_database(args.db, read_only=True) as db:
        demo = db.demo(args.id)
    print(f"wrote {shown(write_demo_file(demo, args.out))}")
    return 0


def _add_import_bag(demo) -> None:
    bag = command(demo, "import-bag", "bring a demo recorded on the real cell (a rosbag2 of the UR driver's "
                                      "topics) into the database (docs/ros2.md)", _import_bag)
    add_db(bag)
    add_scenario(bag, what="the cell whose kinematics and catalogue the demo must match")
    bag.add_argument("bag", help="the rosbag2 folder 'ros2 bag record' wrote (sqlite3 or MCAP), or its .db3/.mcap file")
    bag.add_argument("--objects-from", default=None, metavar="SCENARIO",
                     help="the scenario file that says where the objects lay at the demo's start (default: "
                          "--scenario's); lfd has no saved camera frames to perceive them from")
    bag.add_argument("--teacher", type=teacher_name, default=None, metavar="NAME", help="who demonstrated (default: the bag's name)")
    joints = bag.add_argument_group("joint states (sensor_msgs/msg/JointState; joints mapped by name)")
    joints.add_argument("--topic", type=topic_name, default=None, metavar="TOPIC",
                        help=f"one topic with both arms' joints (default: {DEFAULT_JOINT_TOPIC})")
    joints.add_argument("--topic-left", type=topic_name, default=None, metavar="TOPIC",
                        help="the left arm's own topic (with --topic-right), e.g. /left/joint_states")
    joints.add_argument("--topic-right", type=topic_name, default=None, metavar="TOPIC", help="the right arm's own topic")
    for arm in ("left", "right"):
        joints.add_argument(f"--prefix-{arm}", type=joint_prefix, default=DEFAULT_PREFIXES[arm], metavar="PREFIX",
                            help=f"the {arm} arm's joint-name prefix, the driver's tf_prefix (default: "
                                 f"{DEFAULT_PREFIXES[arm]!r}: {DEFAULT_PREFIXES[arm]}shoulder_pan_joint ...; '' for none)")
    io = bag.add_argument_group("suction outputs (ur_msgs/msg/IOStates)")
    io.add_argument("--io-topic", type=topic_name, default=None, metavar="TOPIC",
                    help=f"one IO topic for both arms (default: {DEFAULT_IO_TOPIC})")
    for arm in ("left", "right"):
        io.add_argument(f"--io-topic-{arm}", type=topic_name, default=None, metavar="TOPIC",
                        help=f"the {arm} arm's own IO topic (its controller's), e.g. /{arm}{DEFAULT_IO_TOPIC}")
        io.add_argument(f"--pin-{arm}", type=at_least(0, MAX_PIN), default=DEFAULT_PINS[arm], metavar="PIN",
                        help=f"the digital output that switches the {arm} suction valve (default: "
                             f"{DEFAULT_PINS[arm]})")
    bag.epilog = (f"Joints are resampled at {RATE_HZ:g} Hz (linear interpolation), suction held from the latest IO "
                  f"message; the TCP is this cell's forward kinematics (world frame). Checked as 'lfd demo import' "
                  f"checks a demo file.")


def _store(db_path, demo, source: str) -> int:
    """Store a checked demo as an imported one: refused (nothing stored) when it is a
    stored demo's duplicate."""
    with RobotDatabase(db_path) as db:
        try:
            return db.add_demo(demo, source=source, origin="imported", unique=True)
        except DuplicateDemoError as err:
            raise DuplicateDemoError(f"{source}: {err}", err.demo_id) from err


def _import(args) -> int:
    scenario = load_scenario(args.scenario)
    demo = read_demo_file(args.file, kinematics=arm_kinematics(scenario.models), assembly=scenario.assembly,
                          cell=scenario.models.directives)
    demo_id = _store(args.db, demo, str(args.file))
    print(f"imported {shown(args.file)} as demo {demo_id} ({shown(demo.teacher)}, {len(demo.samples)} samples)")
    return 0


def _import_bag(args) -> int:
    topics = bag_topics(args.topic, topic_left=args.topic_left, topic_right=args.topic_right,
                        prefix_left=args.prefix_left, prefix_right=args.prefix_right,
                        io_topic=args.io_topic, io_topic_left=args.io_topic_left, io_topic_right=args.io_topic_right,
                        pin_left=args.pin_left, pin_right=args.pin_right)
    scenario = load_scenario(args.scenario)
    objects = start_objects(scenario if args.objects_from is None else load_scenario(args.objects_from))
    teacher = args.teacher or _bag_teacher(Path(args.bag))
    demo = demo_from_bag(args.bag, topics, kinematics=arm_kinematics(scenario.models), objects=objects, teacher=teacher,
                         assembly=scenario.assembly, cell=scenario.models.directives)
    demo_id = _store(args.db, demo, str(args.bag))
    print(f"imported {shown(args.bag)} as demo {demo_id} ({shown(demo.teacher)}, {len(demo.samples)} samples at "
          f"{demo.rate_hz:g} Hz, {demo.duration:.1f} s)")
    return 0


def _bag_teacher(path) -> str:
    """A teacher's name from the bag's own: its printable characters, at most 64."""
    name = "".join(c for c in path.absolute().name if c.isprintable()).strip()[:64]
    return name or "rosbag2"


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
