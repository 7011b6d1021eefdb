"""The bag as the scene of every front end: ``lfd plan --bag`` makes the live camera's
plan, the plan folder records the bag (path and SHA-256), ``lfd execute`` re-perceives
it and refuses it once its bytes changed, ``lfd run --yes --bag`` places every part
(docs/real_camera.md)."""

from __future__ import annotations

import contextlib
import io
import json
import shutil

import numpy as np
import pytest

from bad_inputs import assert_clean_refusal, run_lfd, source_database, state, tree_state
from lfd.bag_files import bag_sha256
from lfd.cli import main
from verify.plan_files import read_plan_folder
from workcell.scenario import DEFAULT_SCENARIO

CHANGED = DEFAULT_SCENARIO.parent / "changed.yaml"
PARTS = {"top_part", "black_part", "left_side_part", "right_side_part"}  # the parts the subtasks place


@pytest.fixture(scope="module")
def planned(request, tmp_path_factory):
    """(folder, bag, the live camera's plan folder, the bag's plan folder) in the changed
    scene: the bag recorded from it (32FC1, raw colour: the live picture bit for bit)."""
    folder = tmp_path_factory.mktemp("bag_front_ends")
    shutil.copy(source_database(request), folder / "lfd.db")
    def lfd(*argv) -> int:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            return main([str(a) for a in argv])

    bag = folder / "scene"
    assert lfd("scene", "record-bag", "--scenario", CHANGED, "--out", bag) == 0
    common = ("--db", folder / "lfd.db", "--scenario", CHANGED)
    assert lfd("plan", *common, "--out", folder / "live") == 0
    assert lfd("plan", *common, "--bag", bag, "--out", folder / "from_bag") == 0
    return folder, bag, folder / "live", folder / "from_bag"


@pytest.mark.slow
def test_a_plan_from_the_bag_is_the_live_cameras(planned):
    folder, bag, live, from_bag = planned
    a, b = read_plan_folder(live), read_plan_folder(from_bag)
    assert a.verification["passed"] and b.verification["passed"]
    assert [m.key for m in a.motions] == [m.key for m in b.motions]
    for m, n in zip(a.motions, b.motions):
        for index in ("ee_on", "ee_off"):  # the adapted grasp and release
            p, q = m.path[getattr(m, index)], n.path[getattr(n, index)]
            assert np.abs(p[1:4] - q[1:4]).max() < 1e-4, (m.key, index, p, q)
            assert min(np.abs(p[4:] - q[4:]).max(), np.abs(p[4:] + q[4:]).max()) < 1e-4, (m.key, index, p, q)
    recorded = json.loads((from_bag / "verification.json").read_text())["scene_bag"]
    assert recorded["path"] == str(bag.resolve()) and recorded["sha256"] == bag_sha256(bag)
    assert recorded["topics"]["depth"] == "/depth/image_raw" and recorded["calibration"] is None
    assert "scene_bag" not in json.loads((live / "verification.json").read_text())


@pytest.mark.slow
def test_execute_refuses_a_bag_changed_since_then_runs_the_plan_in_its_scene(planned, tmp_path, capsys):
    folder, bag, _, from_bag = planned
    plan = tmp_path / "plan"
    shutil.copytree(from_bag, plan)
    before = tree_state(plan)
    metadata = bag / "metadata.yaml"
    original = metadata.read_bytes()
    metadata.write_bytes(original + b"\n# edited\n")
    try:
        status, out, err = run_lfd(["execute", "--out", plan], capsys)
    finally:
        metadata.write_bytes(original)
    assert_clean_refusal(status, err, "has changed since the plan was made from it", "nothing was executed",
                         "lfd plan --bag", "--bag")
    assert out == "" and tree_state(plan) == before
    status, out, err = run_lfd(["execute", "--out", plan], capsys)
    assert status == 0, err[-3000:]
    assert f"in {bag.resolve()}" in err and "success" in out
    execution = json.loads((plan / "verification.json").read_text())["execution"]
    assert set(execution["placement"]) == PARTS and all(p["fastened"] for p in execution["placement"].values())


@pytest.mark.slow
def test_lfd_run_yes_with_a_bag_places_every_part(planned, capsys):
    folder, bag, _, _ = planned
    status, out, err = run_lfd(["run", "--yes", "--db", folder / "lfd.db", "--scenario", CHANGED, "--bag", bag,
                                "--out", folder / "run"], capsys)
    assert status == 0, (out[-3000:], err[-3000:])
    summary = json.loads((folder / "run" / "run.json").read_text())
    placement = summary["execution"]["placement"]
    assert set(placement) == PARTS
    for part, p in placement.items():
        assert p["demonstrated_mm"] < 3.0 and p["demonstrated_deg"] < 2.0 and p["fastened"], (part, p)
    assert summary["execution"]["collisions"] == [] and summary["stage"] == "executed"
    recorded = json.loads((folder / "run" / "plan" / "verification.json").read_text())["scene_bag"]
    assert recorded["sha256"] == bag_sha256(bag)


@pytest.mark.slow
@pytest.mark.parametrize("calibration, words", [
    ("parent: camera_stand\nchild: depth_camera_link\ntranslation: {x: 0, y: 0, z: 1.8}\n"
     "rotation: {x: 0, y: 0, z: 0, w: 1}\n", ["camera_stand", "not a frame of the cell", "table::table"]),
    ("transforms:\n- {parent: world, child: depth_camera_link, translation: {x: 0, y: 0, z: 1.8},\n"
     "   rotation: {x: 0, y: 0, z: 0, w: 1}}\n- {parent: world, child: rgb_camera_link, translation: "
     "{x: 0, y: 0, z: 1.8},\n   rotation: {x: 0, y: 0, z: 0, w: 1}}\n", ["does not see the table", "away"]),
], ids=["unknown frame", "looking away"])
def test_a_plan_from_a_bad_calibration_is_refused_and_nothing_stored_or_planned(calibration, words, planned,
                                                                                tmp_path, capsys):
    folder, bag, _, _ = planned
    (tmp_path / "c.yaml").write_text(calibration)
    before = state(folder / "lfd.db")
    status, out, err = run_lfd(["plan", "--db", folder / "lfd.db", "--scenario", CHANGED, "--bag", bag,
                                "--calibration", tmp_path / "c.yaml", "--out", tmp_path / "plan"], capsys)
    assert_clean_refusal(status, err, *words)
    assert state(folder / "lfd.db") == before and not (tmp_path / "plan").exists()


@pytest.mark.slow
def test_execute_with_another_bag_verifies_the_plan_in_that_bags_scene(planned, tmp_path, capsys):
    folder, bag, _, from_bag = planned
    plan, other = tmp_path / "plan", tmp_path / "another_bag"
    shutil.copytree(from_bag, plan)
    shutil.copytree(bag, other)
    status, out, err = run_lfd(["execute", "--out", plan, "--bag", other], capsys)
    assert status == 0, err[-3000:]
    assert f"in {other}" in err and "success" in out
