"""``lfd run --yes`` in the scene with a mesh obstacle (a drill standing across the black
part's carry), the camera on: perceived as its bounding box, lifted over, verified and
executed with every part placed and nothing touched."""

import json
import math
import os
import shutil

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from lfd.cli import main
from tests.conftest import _only_demos
from tests.test_obstacle_shapes import DRILL_SIZE, MESH_OBSTACLE_SCENARIO
from verify.plan_files import read_plan_folder
from workcell import load_scenario
from workcell.objects import footprint_corners

pytestmark = pytest.mark.slow


@pytest.fixture
def demos(request, tmp_path):
    """A robot database with nine demos and nothing else: LFD_TEST_DEMOS's when set, else
    the first run's."""
    source = os.environ.get("LFD_TEST_DEMOS") or request.getfixturevalue("nine_demos")
    shutil.copy(source, tmp_path / "lfd.db")
    os.chmod(tmp_path / "lfd.db", 0o644)
    _only_demos(tmp_path / "lfd.db")
    return tmp_path / "lfd.db"


def test_lfd_run_lifts_over_a_mesh_obstacle_it_perceives_as_its_bounding_box(demos, tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["run", "--yes", "--scenario", str(MESH_OBSTACLE_SCENARIO), "--db", str(demos), "--out", str(out)])
    printed = capsys.readouterr()
    assert status == 0, printed.out[-3000:] + printed.err[-3000:]
    assert "1 obstacle(s)" in printed.out

    # The camera finds the drill as a box close to the mesh's bounding box, where it stands.
    scenario = load_scenario(MESH_OBSTACLE_SCENARIO)
    (drill,) = scenario.obstacles
    plan = read_plan_folder(out / "plan")
    (seen,) = plan.obstacles
    # The plan names its scenario; read back from there (lfd execute does), the drill is the same.
    assert load_scenario(plan.context.scenario).obstacles == scenario.obstacles
    assert np.allclose(seen.size, DRILL_SIZE, atol=0.015), seen
    assert np.allclose(seen.position, (*drill.pose.xy, scenario.table.top_z + DRILL_SIZE[2] / 2), atol=0.01), seen
    assert abs(math.remainder(seen.yaw - math.radians(drill.pose.yaw_deg), math.pi)) < math.radians(3), seen

    # The black part's carry passes over the drill, the held part above the drill's top.
    (carry,) = [m for m in plan.motions if m.pick == "black_part"]
    footprint = Polygon(footprint_corners(drill.pose.xy, drill.pose.yaw_deg, drill.size)).buffer(0.03)
    over = [row for row in carry.path if footprint.contains(Point(row[1], row[2]))]
    held_height = scenario.assembly.parts["black_part"].size[2]
    assert over and min(row[3] for row in over) > scenario.table.top_z + DRILL_SIZE[2] + held_height

    # Verified, executed: every part at its goal, fastened, nothing touched or pushed.
    summary = json.loads((out / "run.json").read_text())
    assert summary["stage"] == "executed" and summary["execution"]["success"]
    assert all(subtask["passed"] for subtask in summary["verification"].values()), summary["verification"]
    placement = summary["execution"]["placement"]
    assert set(placement) == {"top_part", "black_part", "left_side_part", "right_side_part"}
    for part, p in placement.items():
        assert p["demonstrated_mm"] < 3.0 and p["demonstrated_deg"] < 2.0 and p["fastened"], (part, p)
    assert summary["execution"]["collisions"] == [] and summary["execution"]["disturbed"] == []
    assert "success: 0 unintended contacts" in printed.out
    assert "drill (obstacle)" in (out / "plan" / "preview.html").read_text()
