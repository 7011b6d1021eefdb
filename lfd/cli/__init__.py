"""The ``lfd`` command line.

    lfd run [--scenario FILE] [--db DB] [--out DIR] [--seed S] [--sequence ORDER] [--yes] [--bag BAG]
    lfd evaluate --scenes N --seed S [--workers K] [--ray ADDRESS [--ray-token FILE]] --out DIR
    lfd station [--scenario FILE] [--db DB] [--out DIR] [--port P] [--bag BAG]
    lfd scene show [--scenario FILE] --html OUT [--png OUT]
    lfd scene record-bag [--scenario FILE] --out BAG [--frames N] [--storage sqlite3|mcap] [--color raw|jpeg|png]
                         [--depth 32FC1|16UC1] [--driver NAME] [--depth-topic T] [--color-topic T] ...
    lfd sim pick-place [--scenario FILE] [--part NAME] [--out DIR]
    lfd demo record [--scenario FILE] [--db DB] --count N --seed S [--workers K]
    lfd demo list [--db DB] [--json]
    lfd demo export [--db DB] ID OUT
    lfd demo import [--db DB] [--scenario FILE] FILE
    lfd demo import-bag [--db DB] [--scenario FILE] [--objects-from FILE] [--topic T | --topic-left T --topic-right T]
                        [--prefix-left P] [--prefix-right P] [--io-topic T] [--pin-left N] [--pin-right N] BAG
    lfd demo delete [--db DB] ID [ID ...]
    lfd demo disable [--db DB] ID [ID ...]
    lfd demo enable [--db DB] ID [ID ...]
    lfd perceive [--scenario FILE] [--db DB] [--json] [--png OUT] [--frames N]
                 [--bag BAG [--calibration FILE] [--driver NAME] [--depth-topic T] ...]
    lfd task show [--db DB] [--json] [--report OUT.html]
    lfd learn [--db DB] [--gaussians N|bic] [--select DS] [--w1 W] [--seed S] [--report OUT.html]
    lfd model show [--db DB] [--json]
    lfd adapt [--db DB] [--scenario FILE] [--sequence ORDER] [--json] [--report OUT.html]
    lfd plan [--db DB] [--scenario FILE] [--sequence ORDER] [--bag BAG] --out DIR
    lfd execute --out DIR [--bag BAG]
    lfd export --plan DIR --format ros2 --out DIR [--storage sqlite3|mcap] [--prefix-left P] [--namespace-left NS] ...
    lfd sequence list [--db DB] [--all] [--json]
    lfd sequence suggest [--db DB] ORDER [--json]
    lfd sequence feedback [--db DB] ID (--positive | --negative) [--comment TEXT]

The database defaults to ``lfd.db`` in the current directory (or ``$LFD_DB``). The
commands that only read it (demo list and export, task show, model show, sequence list,
perceive) open it read-only and never create, migrate or change it. Every
command takes ``--verbose`` to show Drake's own messages, which otherwise go to
``lfd.log`` beside the database.

A mistake of the user's (a bad scenario, an unreachable pose, an order that breaks the
task) ends with a one-line message naming the problem and exit status 2; Ctrl-C with
status 130. Anything else is a bug in lfd and shows its traceback (status 1).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from lfd.cli import cell, demos, export, learning, online, sessions, station
from lfd.cli._common import shown
from lfd.database import default_database_path
from lfd.logs import configure
from workcell.errors import UserError

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="lfd", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for group in (sessions, station, cell, demos, online, export, learning):
        group.add_commands(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    configure(args.verbose, Path(getattr(args, "db", None) or default_database_path()).parent)
    try:
        return args.func(args)
    except UserError as err:
        print(f"lfd: error: {shown(err, keep=chr(10))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lfd: interrupted", file=sys.stderr)
        return 130
