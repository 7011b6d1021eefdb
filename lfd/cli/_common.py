"""What the command groups share: the common options, the database, argument types."""

from __future__ import annotations

import argparse
import errno
from pathlib import Path

from lfd.database import RobotDatabase, default_database_path
from lfd.database_files import check_database_path
from lfd.sequences import SequenceError, check_comment
from lfd.task import learn_task
from workcell.camera import DEFAULT_FRAMES
from workcell.errors import clip, cut, escaped
from workcell.scenario import DEFAULT_SCENARIO

__all__ = ["command", "add_db", "add_scenario", "add_frames", "add_json", "at_least", "existing_database",
           "learned_task", "DEFAULT_SCENARIO", "SEED", "WORKERS", "ID", "fraction", "output_file", "output_folder",
           "comment_text", "shown", "MAX_FRAMES", "topic_name", "joint_prefix", "teacher_name", "DEMOS", "MAX_DEMOS",
           "PORT", "realtime_rate"]

MAX_SEED = 2**32 - 1  # numpy's and scikit-learn's random generators take 32-bit seeds
MAX_WORKERS = 64
MAX_FRAMES = 300  # ten seconds of the depth camera
MAX_DEMOS = 1000  # demos a session records (as lfd run bounds them): a few hours of recording
MIN_REALTIME_RATE, MAX_REALTIME_RATE = 0.01, 100.0



def add_db(parser, extra: str = "") -> None:
    parser.add_argument("--db", default=default_database_path(),
                        help=f"robot database (default: {default_database_path()}; set LFD_DB to change){extra}")


def add_scenario(parser, default=DEFAULT_SCENARIO, what: str = "scenario YAML") -> None:
    parser.add_argument("--scenario", default=None, help=f"{what} (default: {default})")


def add_frames(parser) -> None:
    parser.add_argument("--frames", type=at_least(1, MAX_FRAMES), default=DEFAULT_FRAMES,
                        help=f"depth frames to filter (median; default {DEFAULT_FRAMES} = 0.3 s at 30 Hz)")


def add_json(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON for machines")


def at_least(minimum: int, maximum: int | None = None):
    """An argparse type: a whole number of at least ``minimum`` (and at most ``maximum``)."""
    def parse(text: str) -> int:
        digits = text.strip().lstrip("+-")
        if not digits.isdigit() or not digits.isascii() or len(digits) > 30:
            raise argparse.ArgumentTypeError(f"{cut(text)} is not a whole number")
        value = int(text)
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value}: must be at least {minimum}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{value}: must be at most {maximum}")
        return value

    parse.__name__ = f"at least {minimum}"
    return parse


SEED = at_least(0, MAX_SEED)
DEMOS = at_least(1, MAX_DEMOS)
PORT = at_least(0, 65535)
WORKERS = at_least(1, MAX_WORKERS)
ID = at_least(1)


def fraction(text: str) -> float:
    """An argparse type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{cut(text)} is not a number") from None
    if not 0.0 <= value <= 1.0:  # NaN fails too
        raise argparse.ArgumentTypeError(f"{cut(text)}: give a weight in [0, 1]")
    return value


def realtime_rate(text: str) -> float:
    """An argparse type: how fast a simulation plays, 0 (as fast as it can) or a finite
    rate from :data:`MIN_REALTIME_RATE` to :data:`MAX_REALTIME_RATE` (1: real time)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{cut(text)} is not a number") from None
    if value != 0.0 and not MIN_REALTIME_RATE <= value <= MAX_REALTIME_RATE:  # NaN and infinities fail too
        raise argparse.ArgumentTypeError(f"{cut(text)}: give 0 (as fast as it can) or a rate from "
                                         f"{MIN_REALTIME_RATE} to {MAX_REALTIME_RATE:g} (1 = real time)")
    return value


def _place(text: str) -> Path:
    if not text or "\0" in text:
        raise argparse.ArgumentTypeError("give a path")
    path = Path(text)
    try:
        for folder in path.absolute().parents:
            if folder.exists() and not folder.is_dir():
                raise argparse.ArgumentTypeError(f"{clip(text, 200)}: {clip(folder, 200)} is a file, not a folder")
        path.is_dir()  # a name the file system cannot take (too long) is refused here, not as lfd's error
    except OSError as err:
        fix = "give a shorter name" if err.errno == errno.ENAMETOOLONG else "give another path"
        raise argparse.ArgumentTypeError(f"{clip(text, 120)}: {err.strerror}; {fix}") from None
    return path


def output_file(text: str) -> str:
    """An argparse type: where a file will be written (not a folder, not under a file)."""
    if _place(text).is_dir():
        raise argparse.ArgumentTypeError(f"{clip(text, 200)} is a folder; give the file's name")
    return text


def output_folder(text: str) -> str:
    """An argparse type: a folder to write into (missing or a folder, not a file or under one)."""
    path = _place(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{clip(text, 200)} is a file; give a folder (it is made if missing)")
    return text


_ROS_NAME = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_/")
_MAX_ROS_NAME = 256


def topic_name(text: str) -> str:
    """An argparse type: a ROS 2 topic as a bag names it (``/joint_states``: absolute,
    letters, digits, ``_`` and ``/``)."""
    if not text.startswith("/") or len(text) > _MAX_ROS_NAME or not set(text) <= _ROS_NAME or "//" in text:
        raise argparse.ArgumentTypeError(f"{cut(text)} is not a ROS 2 topic as a bag names it (like /joint_states: "
                                         f"starts with /, then letters, digits, _ and /)")
    return text


def joint_prefix(text: str) -> str:
    """An argparse type: a joint-name prefix (the UR driver's ``tf_prefix``: ``left_``), or ''."""
    if len(text) > 64 or not set(text) <= _ROS_NAME - {"/"}:
        raise argparse.ArgumentTypeError(f"{cut(text)} is not a joint-name prefix (letters, digits and _, like "
                                         f"left_; '' for none)")
    return text


def teacher_name(text: str) -> str:
    """An argparse type: a teacher's name as a demo stores it (1 to 64 printable characters)."""
    if not text.strip() or len(text) > 64 or not text.isprintable():
        raise argparse.ArgumentTypeError(f"{cut(text)}: give a name of 1 to 64 printable characters")
    return text


def comment_text(text: str) -> str:
    """An argparse type: a comment as :func:`lfd.sequences.check_comment` allows it."""
    try:
        return check_comment(text)
    except SequenceError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def shown(text, keep: str = "") -> str:
    """Stored text (a teacher's name, a comment) as the terminal may show it: control
    characters but those in ``keep`` escaped, so nothing stored can move the cursor or
    recolour the screen."""
    return escaped(text, keep)


def existing_database(path, read_only: bool = False):
    """The robot database at ``path`` (``read_only``: opened with SQLite's mode=ro); an
    error that says how to make one if there is none."""
    check_database_path(Path(path), read_only=True)  # a command that needs its demos: the file must be there
    return RobotDatabase(path, read_only=read_only)


def learned_task(db):
    """(task, demos by id) from every demo in the database."""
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
