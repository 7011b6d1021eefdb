"""What the command groups share: the common options, the database, argument types."""

from __future__ import annotations

import argparse
from pathlib import Path

from workcell.camera import DEFAULT_FRAMES
from workcell.scenario import DEFAULT_SCENARIO

__all__ = ["command", "add_db", "add_scenario", "add_frames", "add_json", "at_least", "existing_database",
           "learned_task", "DEFAULT_SCENARIO"]


def add_db(parser, extra: str = "") -> None:
    from lfd.database import default_database_path

    parser.add_argument("--db", default=default_database_path(),
                        help=f"robot database (default: {default_database_path()}; set LFD_DB to change){extra}")


def add_scenario(parser, default=DEFAULT_SCENARIO, what: str = "scenario YAML") -> None:
    parser.add_argument("--scenario", default=None, help=f"{what} (default: {default})")


def add_frames(parser) -> None:
    parser.add_argument("--frames", type=at_least(1), default=DEFAULT_FRAMES,
                        help=f"depth frames to filter (median; default {DEFAULT_FRAMES} = 0.3 s at 30 Hz)")


def add_json(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON for machines")


def at_least(minimum: int):
    """An argparse type: a whole number of at least ``minimum``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value}: must be at least {minimum}")
        return value

    parse.__name__ = f"at least {minimum}"
    return parse


def existing_database(path):
    """The robot database at ``path``; an error that says how to make one if there is none."""
    from lfd.database import DatabaseError, RobotDatabase

    if not Path(path).exists():
        raise DatabaseError(f"{path}: no robot database there; record demos with "
                            f"'lfd demo record --db {path} --count 9 --seed 0' or give --db")
    return RobotDatabase(path)


def learned_task(db):
    """(task, demos by id) from every demo in the database."""
    from lfd.task import learn_task

    demos = {d.id: db.demo(d.id) for d in db.demos()}
    return learn_task(demos), demos


def _verbose_parent() -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    parent.add_argument("-v", "--verbose", action="store_true",
                        help="also show Drake's and the libraries' own messages (else only in the log file)")
    return parent


def command(subparsers, name: str, help: str, func) -> argparse.ArgumentParser:
    """A leaf command ``name`` of ``subparsers`` that runs ``func(args)``, with --verbose."""
    parser = subparsers.add_parser(name, help=help, description=help, parents=[_verbose_parent()])
    parser.set_defaults(func=func)
    return parser
