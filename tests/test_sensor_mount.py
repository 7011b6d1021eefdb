"""A second product, the sensor mount (models/assembly/sensor_mount.yaml), end to end from
nothing like the gripper: its parts are longer along y than along x, the cover goes on
the spacer that an earlier subtask places (so some orders are refused), the left arm
does two subtasks in a row, and the sensor is a cylinder given as a mesh."""

import json
import os
import shutil
import sqlite3
import subprocess

import pytest

from tests.bad_inputs import run_lfd
from tests.conftest import LFD, _only_demos
from models import MODELS_DIR

SCENES = MODELS_DIR / "scenarios" / "sensor_mount"
PARTS = {"spacer", "cover", "sensor", "bracket"}
LONGER_ALONG_Y = {"spacer", "cover", "bracket"}  # and the plate they are placed against
DEMOS = 6
# One worker builds the run from nothing (about three minutes) and runs every test on it.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("sensor_mount"), pytest.mark.from_nothing]


@pytest.fixture(scope="module")
def sensor_mount_run(tmp_path_factory):
    """``lfd run --yes`` with the sensor mount's scenes in an empty folder: (folder, process).
    While developing, ``LFD_TEST_SENSOR_MOUNT_DEMOS=FILE`` puts a copy of a database with
    its demos there first (CI never sets it)."""
    folder = tmp_path_factory.mktemp("sensor_mount")
    if os.environ.get("LFD_TEST_SENSOR_MOUNT_DEMOS"):
        shutil.copy(os.environ["LFD_TEST_SENSOR_MOUNT_DEMOS"], folder / "lfd.db")
        _only_demos(folder / "lfd.db")
    run = subprocess.run(LFD + ["run", "--yes", "--demos", str(DEMOS), "--demo-scenario", str(SCENES / "default.yaml"),
                                "--scenario", str(SCENES / "changed.yaml")],
                         cwd=folder, capture_output=True, text=True, timeout=1500)
    return folder, run


@pytest.mark.long
def test_the_sensor_mount_from_nothing_places_and_fastens_every_part(sensor_mount_run):
    folder, run = sensor_mount_run
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    if not os.environ.get("LFD_TEST_SENSOR_MOUNT_DEMOS"):
        assert f"0 demos of {DEMOS}: the teachers demonstrate {DEMOS} more" in run.stdout
    summary = json.loads((folder / "out" / "run.json").read_text())
    placement = summary["execution"]["placement"]
    assert set(placement) == PARTS
    for part, p in placement.items():
        assert p["demonstrated_mm"] < 3.0 and p["demonstrated_deg"] < 2.0 and p["fastened"], (part, p)
        if part in LONGER_ALONG_Y:  # measured in the catalogue's frames turned to the canonical ones
            assert p["demonstrated_deg"] < 1.0, (part, p)
    assert summary["execution"]["collisions"] == [] and summary["execution"]["disturbed"] == []
    assert summary["stage"] == "executed" and summary["feedback"]["positive"]
    assert summary["order"] == ["left_1", "left_2", "right_1", "right_2"]
    # The camera found the cylinder among the boxes, and the tool in the left arm's way.
    assert "the camera finds cover, bracket, mount_plate, sensor, spacer; 1 obstacle(s)" in run.stdout


def test_the_learned_task_puts_the_cover_on_the_spacer_after_it(sensor_mount_run, capsys):
    folder, _ = sensor_mount_run
    status, out, err = run_lfd(["task", "show", "--json", "--db", folder / "lfd.db"], capsys)
    assert status == 0, err
    task = json.loads(out)
    assert task["disagreeing"] == {}
    learned = [(s["key"], s["pick"], s["relation"], s["place"], s["depends_on"]) for s in task["subtasks"]]
    assert learned == [("left_1", "spacer", "on", "mount_plate", []),
                       ("left_2", "cover", "on", "spacer", ["left_1"]),  # the left arm twice in a row
                       ("right_1", "sensor", "beside", "mount_plate", []),
                       ("right_2", "bracket", "beside", "mount_plate", [])]


@pytest.mark.parametrize("order", ["cover,spacer,sensor,bracket", "left_2,right_1,left_1,right_2",
                                   "sensor,bracket,cover,spacer"])
def test_an_order_that_puts_the_cover_before_the_spacer_is_refused_with_the_reason(sensor_mount_run, capsys,
                                                                                  order):
    folder, _ = sensor_mount_run
    database = folder / "lfd.db"
    stored = sqlite3.connect(database).execute("SELECT COUNT(*) FROM sequences").fetchone()[0]
    status, out, err = run_lfd(["sequence", "suggest", order, "--db", database], capsys)
    assert status == 2, out + err
    assert "left_2 places cover on spacer, which left_1 places" in err and "left_1 comes first" in err, err
    assert sqlite3.connect(database).execute("SELECT COUNT(*) FROM sequences").fetchone()[0] == stored
    # An order that keeps the spacer first is taken.
    status, out, err = run_lfd(["sequence", "suggest", "sensor,spacer,bracket,cover", "--db", database], capsys)
    assert status == 0, err


def test_the_sensor_mount_is_evaluated_over_randomised_scenes(sensor_mount_run, tmp_path, capsys):
    folder, _ = sensor_mount_run
    database = tmp_path / "robot.db"
    shutil.copy(folder / "lfd.db", database)
    status, out, err = run_lfd(["evaluate", "--scenes", "2", "--seed", "0", "--db", database,
                                "--scenario", SCENES / "default.yaml", "--out", tmp_path / "evaluation"], capsys)
    assert status == 0, out + err
    assert "success rate 100.0% (2/2); 0 executed motions collided" in out, out
    evaluation = json.loads((tmp_path / "evaluation" / "evaluation.json").read_text())
    for scene in evaluation["scenes_detail"]:
        assert set(scene["execution"]["placement"]) == PARTS
        # Any order the scene took keeps the spacer before the cover.
        assert scene["order"].index("left_1") < scene["order"].index("left_2")
