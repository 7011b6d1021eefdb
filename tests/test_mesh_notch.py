"""Mesh parts through the whole loop: the cup on a part's grasp face (never over an
L-bracket's notch), parts seen from above as their outlines (a part stands in another's
notch, where a bounding box would refuse it), the L's collision shape leaving its notch
free, and the bracket-and-block product (models/assembly/bracket_block.yaml)
demonstrated, learned, adapted to a changed layout, verified and assembled."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from shapely.geometry import MultiPoint, Point, Polygon
from pydrake.math import RigidTransform, RotationMatrix

from lfd.cli import main
from lfd.teachers import TEACHERS, script_demo
from models import MODELS_DIR
from verify.collision import CellChecker
from workcell import load_scenario
from workcell.arm_poses import REST
from workcell.assembly import load_assembly
from workcell.kinematics import arm_kinematics
from workcell.objects import SceneObject, footprint_corners, footprints_overlap
from workcell.polygons import footprints_intersect, part_footprints
from workcell.scenario import ObjectPose, ScenarioError, check_placement
from workcell.scripted import goal_pick_place
from workcell.station import build_station
from workcell.suction import HeldPart, SuctionParams, seal_on

PRODUCT = MODELS_DIR / "assembly" / "bracket_block.yaml"
DEMO_SCENE = MODELS_DIR / "scenarios" / "bracket_block.yaml"
CHANGED_SCENE = MODELS_DIR / "scenarios" / "bracket_block_changed.yaml"
MESH_SCENE = MODELS_DIR / "scenarios" / "mesh_parts.yaml"
BLOCK_IN_BRACKET = (0.018, 0.0205)  # the block's goal in the bracket's frame (the catalogue's goals' difference)
GAP = 0.003  # m from the block to either arm of the bracket at the goal


@pytest.fixture(scope="module")
def product():
    return load_assembly(str(PRODUCT))


def test_an_outline_check_accepts_a_part_in_the_notch_that_a_bounding_box_refuses(product):
    bracket, block = product.parts["bracket"], product.parts["block"]
    at_goal = part_footprints(block, BLOCK_IN_BRACKET, 0.0)
    assert footprints_overlap(footprint_corners((0.0, 0.0), 0.0, bracket.size), at_goal[0])  # the boxes overlap
    assert not footprints_intersect(part_footprints(bracket, (0.0, 0.0), 0.0), at_goal)  # the outlines do not
    # Moved a millimetre more than the gap towards either arm, it does intersect the bracket.
    for dx, dy in ((-(GAP + 0.001), 0.0), (0.0, -(GAP + 0.001))):
        moved = part_footprints(block, (BLOCK_IN_BRACKET[0] + dx, BLOCK_IN_BRACKET[1] + dy), 0.0)
        assert footprints_intersect(part_footprints(bracket, (0.0, 0.0), 0.0), moved)
    # Turned with the bracket, the same.
    turned = part_footprints(bracket, (0.7, -0.2), 40.0)
    c, s = math.cos(math.radians(40)), math.sin(math.radians(40))
    xy = np.array([0.7, -0.2]) + [c * BLOCK_IN_BRACKET[0] - s * BLOCK_IN_BRACKET[1],
                                  s * BLOCK_IN_BRACKET[0] + c * BLOCK_IN_BRACKET[1]]
    assert not footprints_intersect(turned, part_footprints(block, xy, 40.0))


def test_a_scene_and_a_catalogue_take_a_part_in_the_notch_and_refuse_one_in_an_arm(product, tmp_path):
    assert product.nested_in("block") == "bracket" and product.nested_in("bracket") is None
    scenario = load_scenario(DEMO_SCENE)
    bracket_xy = np.array([0.62, -0.05])
    inside = {**scenario.parts, "bracket": ObjectPose(xy=tuple(bracket_xy), yaw_deg=0.0),
              "block": ObjectPose(xy=tuple(bracket_xy + BLOCK_IN_BRACKET), yaw_deg=0.0)}
    check_placement(replace(scenario, parts=inside), product)
    into_the_arm = {**inside, "block": ObjectPose(xy=tuple(bracket_xy + BLOCK_IN_BRACKET - [GAP + 0.002, 0.0]),
                                                  yaw_deg=0.0)}
    with pytest.raises(ScenarioError, match="parts.block: intersects parts.bracket"):
        check_placement(replace(scenario, parts=into_the_arm), product)

    data = yaml.safe_load(PRODUCT.read_text())
    for part in ("cylinder", "bracket"):
        data["parts"][part]["mesh"] = f"package://lfd_models/assembly/{data['parts'][part]['mesh']}"
    data["goal"]["block"]["xyz"][0] -= GAP + 0.002
    path = tmp_path / "catalogue.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match="the assembled (block intersects bracket|bracket intersects block)"):
        load_assembly(str(path))


def test_the_brackets_collision_pieces_are_its_outline_and_leave_the_notch_free(product):
    bracket = product.parts["bracket"]
    pieces = bracket.collision_hulls
    assert len(pieces) > 1  # the hull alone would fill the notch
    union = MultiPoint(pieces[0][:, :2]).convex_hull
    for piece in pieces[1:]:
        union = union.union(MultiPoint(piece[:, :2]).convex_hull)
    assert union.symmetric_difference(Polygon(bracket.outline)).area < 1e-9
    assert all(np.allclose(sorted(set(piece[:, 2])), [-0.015, 0.015]) for piece in pieces)
    assert not any(MultiPoint(p[:, :2]).convex_hull.contains(Point(BLOCK_IN_BRACKET)) for p in pieces)
    (cylinder,) = product.parts["cylinder"].collision_hulls  # a convex outline: the hull, as before
    assert np.array_equal(cylinder, product.parts["cylinder"].hull)

    # The verification's checker measures the block in the notch 3 mm from the bracket.
    scenario = load_scenario(DEMO_SCENE)
    bracket_at = SceneObject("bracket", (0.62, -0.05, 0.015), 0.0, tuple(bracket.size), yaw_symmetry=1)
    block_at = SceneObject("block", (0.62 + BLOCK_IN_BRACKET[0], -0.05 + BLOCK_IN_BRACKET[1], 0.02), 0.0,
                           tuple(product.parts["block"].size))
    checker = CellChecker.build(scenario, {"bracket": bracket_at, "block": block_at}, [])
    distance, other = checker.part_clearance("block", checker.configuration(REST), ignore={"table"})
    assert other == "bracket" and distance == pytest.approx(GAP, abs=2e-4)


def _seals(spec, X_WP: RigidTransform, X_WT: RigidTransform) -> bool:
    held = HeldPart.of(spec, body_index=0)
    return seal_on(X_WP.inverse() @ X_WT, size=spec.size, faces=held.faces, params=SuctionParams()) is not None


def test_the_script_and_every_teacher_put_the_cup_on_the_brackets_grasp_face():
    scenario = load_scenario(MESH_SCENE)
    spec = scenario.assembly.parts["bracket"]
    station = build_station(scenario, cameras=False)
    context = station.create_context()
    X_WP = station.part_pose(context, "bracket")
    # The bounding box's centre is 7 mm from the notch's corner: a cup there does not seal.
    centre = RigidTransform(RotationMatrix.MakeXRotation(math.pi), [0.0, 0.0, spec.height / 2])
    assert not _seals(spec, X_WP, X_WP @ centre)

    task = goal_pick_place(station, context, "bracket", "right")
    assert np.allclose(X_WP.inverse() @ task.X_W_grasp.translation(), spec.grasp_point, atol=1e-9)
    assert _seals(spec, X_WP, task.X_W_grasp)

    kinematics = arm_kinematics(scenario.models)
    rest_tcp = {arm: kinematics[arm].tcp_pose(REST[arm]) for arm in ("left", "right")}
    poses = {name: station.part_pose(context, name) for name in station.part_bodies}
    for seed, name in enumerate(sorted(TEACHERS)):
        script = script_demo(TEACHERS[name], scenario.assembly, poses, rest_tcp=rest_tcp,
                             rng=np.random.default_rng(seed), table_top_z=station.table_top_z)
        (subtask,) = [s for s in script.subtasks if s.part == "bracket"]
        at_grasp = script.tcp["right"][int(np.searchsorted(script.times, subtask.t_grasp))]
        lifted = RigidTransform(at_grasp.rotation(), at_grasp.translation() + [0.0, 0.0, 0.001])  # the press undone
        assert _seals(spec, X_WP, lifted), name


def test_a_box_parts_grasp_point_is_its_tops_centre_and_the_default_product_nests_nothing():
    assembly = load_assembly()
    for name, spec in assembly.parts.items():
        assert np.array_equal(spec.grasp_point, [0.0, 0.0, spec.size[2] / 2]), name
        assert assembly.nested_in(name) is None and spec.collision_hulls is None


@pytest.mark.slow
@pytest.mark.long
@pytest.mark.from_nothing
def test_the_bracket_and_block_product_is_demonstrated_learned_adapted_and_assembled(tmp_path, capsys):
    """Three demos (seeded), the task learned from them (three selected per sub-path),
    and ``lfd run --yes`` in the changed layout: perceived, adapted, verified, executed:
    every part where the demos placed it to 2 mm and 1 degree, fastened, nothing touched."""
    db = str(tmp_path / "lfd.db")
    assert main(["demo", "record", "--scenario", str(DEMO_SCENE), "--db", db, "--count", "3", "--seed", "0",
                 "--workers", "2"]) == 0
    assert main(["learn", "--db", db, "--select", "3", "--report", str(tmp_path / "learning.html")]) == 0
    out = tmp_path / "out"
    status = main(["run", "--yes", "--db", db, "--out", str(out), "--demos", "3", "--demo-scenario", str(DEMO_SCENE),
                   "--scenario", str(CHANGED_SCENE)])
    printed = capsys.readouterr()
    assert status == 0, printed.out[-3000:] + printed.err[-3000:]
    assert "the camera finds block, base_part, bracket, cylinder; 0 obstacle(s)" in printed.out
    summary = json.loads((out / "run.json").read_text())
    assert summary["stage"] == "executed" and summary["execution"]["success"]
    assert all(subtask["passed"] for subtask in summary["verification"].values()), summary["verification"]
    placement = summary["execution"]["placement"]
    assert set(placement) == {"cylinder", "bracket", "block"}
    for part, p in placement.items():
        assert p["demonstrated_mm"] < 2.0 and p["demonstrated_deg"] < 1.0 and p["fastened"], (part, p)
    assert summary["execution"]["collisions"] == [] and summary["execution"]["disturbed"] == []
