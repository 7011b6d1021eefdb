import pytest

from workcell import build_station, load_scenario


@pytest.fixture(scope="session")
def default_scenario():
    return load_scenario()


@pytest.fixture(scope="session")
def default_station(default_scenario):
    return build_station(default_scenario)


@pytest.fixture(scope="session")
def nine_demos(tmp_path_factory):
    """A robot database with nine demos of the default scene by three teachers (seed 0).

    Recorded once per test session through the command line, two processes at a time.
    While developing, ``LFD_TEST_DEMOS=FILE`` reuses a copy of such a database instead
    (CI never sets it).
    """
    import os
    import shutil

    from lfd.cli import main

    path = tmp_path_factory.mktemp("demos") / "robot.db"
    if os.environ.get("LFD_TEST_DEMOS"):
        shutil.copy(os.environ["LFD_TEST_DEMOS"], path)
        return path
    assert main(["demo", "record", "--db", str(path), "--count", "9", "--seed", "0",
                 "--workers", "2"]) == 0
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
