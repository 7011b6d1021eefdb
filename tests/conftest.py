import os
import shutil
import sqlite3
import subprocess
import sys

import pytest

from tests.workers import built_once
from workcell import build_station, load_scenario


@pytest.fixture(scope="session", autouse=True)
def working_folder(tmp_path_factory):
    """Each worker works in a folder of its own, not in the checkout: a command run
    without ``--db`` writes its ``lfd.log`` there."""
    with pytest.MonkeyPatch.context() as patch:
        if os.environ.get("LFD_TEST_DEMOS"):  # a relative name still names the file from there
            patch.setenv("LFD_TEST_DEMOS", os.path.abspath(os.environ["LFD_TEST_DEMOS"]))
        patch.chdir(tmp_path_factory.mktemp("cwd"))
        yield


def pytest_collection_modifyitems(items):
    """On xdist's workers, the tests marked ``long`` first: xdist hands tests out in this
    order, so both workers start on long ones and end together on short ones. (Run
    serially, the files' order: each module's fixtures are made once.)

    Most tests wait for the first run's recording (:func:`first_run`), which one worker
    builds. The first long test handed out needs it, so that build starts at once; the
    tests marked ``from_nothing`` (a product recorded from nothing of its own) come
    next, so the other worker records that meanwhile rather than wait for the first."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        items.sort(key=lambda item: item.get_closest_marker("long") is None)
        beside = [item for item in items if item.get_closest_marker("from_nothing")]
        rest = [item for item in items if not item.get_closest_marker("from_nothing")]
        items[:] = rest[:1] + beside + rest[1:]


@pytest.fixture(scope="session")
def default_scenario():
    return load_scenario()


@pytest.fixture(scope="session")
def default_station(default_scenario):
    return build_station(default_scenario)


LFD = [sys.executable, "-m", "lfd.cli"]


@pytest.fixture(scope="session")
def first_run(tmp_path_factory):
    """``lfd run --yes`` in an empty folder, as a newcomer types it: it records nine demos
    of the default scene (three teachers, seed 0), learns, works in the changed scene and
    executes. (folder, the finished process). Run once for all workers; the folder is
    theirs to read, not to change. While developing, ``LFD_TEST_DEMOS=FILE`` puts a copy
    of such a database there first (CI never sets it)."""

    def run(folder):
        if os.environ.get("LFD_TEST_DEMOS"):
            shutil.copy(os.environ["LFD_TEST_DEMOS"], folder / "lfd.db")
            _only_demos(folder / "lfd.db")
        done = subprocess.run(LFD + ["run", "--yes"], cwd=folder, capture_output=True, text=True, timeout=1500)
        return {"args": done.args, "returncode": done.returncode, "stdout": done.stdout, "stderr": done.stderr}

    folder, done = built_once(tmp_path_factory, "first_run", run)
    return folder, subprocess.CompletedProcess(**done)


def _only_demos(path) -> None:
    """Keep a robot database's demos, drop what learning and running stored."""
    with sqlite3.connect(path) as connection:
        for table in ("runs", "feedback", "sequences", "models"):
            connection.execute(f"DELETE FROM {table}")


@pytest.fixture(scope="session")
def nine_demos(first_run, tmp_path_factory):
    """A robot database with nothing but the nine demos the first run recorded: each
    worker's own copy (a second or so), so that no test sees another worker's open one."""
    folder, run = first_run
    assert run.returncode in (0, 1), run.stderr[-3000:]
    path = tmp_path_factory.mktemp("demos") / "robot.db"
    shutil.copy(folder / "lfd.db", path)
    _only_demos(path)
    return path


@pytest.fixture(scope="session")
def learned_model(nine_demos):
    """The model learned with the default parameters from the nine simulated demos."""
    from lfd.database import RobotDatabase
    from lfd.learning import learn_paths
    from lfd.task import learn_task

    with RobotDatabase(nine_demos) as db:
        demos = {d.id: db.demo(d.id) for d in db.demos() if d.origin == "simulated"}
    return learn_paths(learn_task(demos))
