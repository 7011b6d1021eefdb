"""Grippers as catalogue entries (workcell/grippers): the round 40 mm cup and the double
cup (two 20 mm cups 28 mm apart), each loaded as its own model, sealing by its own cups,
holding its own force, and checked against the parts before a run."""

import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest
import yaml
from pydrake.math import RigidTransform, RotationMatrix

from models import MODELS_DIR
from lfd.online import OnlinePhase
from tests.bad_inputs import run_lfd
from verify.plan import verify_scene
from verify.seal import seal_at_grasp
from workcell import ScenarioError, load_assembly, load_scenario
from workcell.assembly import DEFAULT_ASSEMBLY
from workcell.grippers import DOUBLE_CUP, GRIPPERS, SUCTION_CUP
from workcell.kinematics import ArmKinematics
from workcell.objects import scene_objects
from workcell.arm_poses import REST
from workcell.scenario import parse_scenario
from workcell.station import build_station
from workcell.suction import HeldPart, seal_face, seal_grasp_face

DOUBLE_CUP_SCENARIO = MODELS_DIR / "scenarios" / "double_cup.yaml"
CUP_DOWN = RotationMatrix.MakeXRotation(math.pi)
SIDE_PART = np.array([0.05, 0.04, 0.06])  # the side parts' box: the narrowest top face of the product


def _scenario_data(**models) -> dict:
    data = yaml.safe_load(DOUBLE_CUP_SCENARIO.read_text())
    data["models"] = models
    return data


def _on_top(x: float, y: float, yaw: float = 0.0, size=SIDE_PART) -> RigidTransform:
    """The TCP at (x, y) on a box's top face, cup down, turned by ``yaw`` about the face normal."""
    return RigidTransform(RotationMatrix.MakeZRotation(yaw) @ CUP_DOWN, [x, y, size[2] / 2])


def test_the_catalogue_holds_both_grippers_and_an_unknown_one_is_refused_naming_those_there_are():
    assert set(GRIPPERS) == {"suction_cup", "double_cup"}
    with pytest.raises(ScenarioError, match=r"models.gripper: 'vacuum_9' is no gripper lfd knows; name one of "
                                            r"double_cup, suction_cup"):
        parse_scenario(_scenario_data(gripper="vacuum_9"), "s.yaml")
    with pytest.raises(ScenarioError, match=r"models.gripper: expected a gripper's name"):
        parse_scenario(_scenario_data(gripper=3), "s.yaml")
    assert load_scenario(DOUBLE_CUP_SCENARIO).gripper is DOUBLE_CUP
    assert load_scenario().gripper is SUCTION_CUP  # a scenario that names none: the cell's round cup


def test_the_double_cup_seals_only_with_both_cups_over_the_face():
    double, single = DOUBLE_CUP.suction_params(), SUCTION_CUP.suction_params()
    assert double.max_force == 44.0 and single.max_force == 88.0
    for params in (double, single):
        assert seal_face(_on_top(0.0, 0.0), SIDE_PART, params) is not None
    # 15 mm towards the face's end: the round cup's centre is still over it, the double
    # cup's outer cup (29 mm out) is past the 25 mm edge.
    assert seal_face(_on_top(0.015, 0.0), SIDE_PART, single) is not None
    assert seal_face(_on_top(0.015, 0.0), SIDE_PART, double) is None
    # Turned a quarter: the bar lies across the 40 mm width, 14 mm either side of the centre.
    assert seal_face(_on_top(0.0, 0.0, math.pi / 2), SIDE_PART, double) is not None
    assert seal_face(_on_top(0.0, 0.008, math.pi / 2), SIDE_PART, double) is None


def test_on_a_mesh_face_the_double_cup_seals_where_both_discs_fit_and_nowhere_else():
    bracket = load_assembly("package://lfd_models/assembly/mesh_parts.yaml").parts["bracket"]
    held = HeldPart.of(bracket, body_index=0)
    (centre, _), = bracket.grasp_faces
    outline, = bracket.grasp_outlines
    params = DOUBLE_CUP.suction_params()
    sealed, refused_where_round_seals = 0, 0
    for x in np.linspace(-0.05, 0.05, 21):
        for y in np.linspace(-0.04, 0.04, 17):
            for yaw in (0.0, math.pi / 2):
                X_PT = RigidTransform(RotationMatrix.MakeZRotation(yaw) @ CUP_DOWN, [x, y, centre[2]])
                seals = seal_grasp_face(X_PT, held.faces, params) is not None
                # The cups in the part's frame: the cup-down TCP mirrors its y.
                assert seals == DOUBLE_CUP.fits_on(outline, np.array([x, y]), -yaw), (x, y, yaw)
                sealed += seals
                round_seals = seal_grasp_face(X_PT, held.faces, SUCTION_CUP.suction_params()) is not None
                refused_where_round_seals += round_seals and not seals
    assert sealed > 20 and refused_where_round_seals > 5


def test_a_part_the_gripper_cannot_hold_is_refused_before_a_run(tmp_path):
    catalogue = yaml.safe_load((MODELS_DIR / "assembly" / "assembly.yaml").read_text())
    narrow = json.loads(json.dumps(catalogue))
    for side in ("left_side_part", "right_side_part"):
        narrow["parts"][side]["size"] = [0.025, 0.02, 0.06]  # the cups' centres 28 mm apart overhang it
    heavy = json.loads(json.dumps(catalogue))
    heavy["parts"]["black_part"]["mass"] = 5.0  # 49.1 N: beyond the double cup's 44 N
    for name, data, message in (
            ("narrow", narrow, r"the double_cup gripper \(two 20 mm vacuum cups 28 mm apart, 48 x 20 mm\) fits on "
                               r"no flat upward face of left_side_part; use a gripper whose cups fit on it"),
            ("heavy", heavy, r"the double_cup gripper holds 44 N, less than black_part's weight \(49.1 N\); use a "
                             r"gripper that holds more")):
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(data))
        with pytest.raises(ScenarioError, match=message):
            parse_scenario(_scenario_data(gripper="double_cup", assembly=str(path)), "s.yaml")
        parse_scenario(_scenario_data(gripper="suction_cup", assembly=str(path)), "s.yaml")  # the round cup holds it


def test_the_station_and_the_kinematics_carry_the_scenarios_gripper():
    scenario = load_scenario(DOUBLE_CUP_SCENARIO)
    station = build_station(scenario, cameras=False)
    inspector = station.scene_graph.model_inspector()
    for arm in ("left", "right"):
        body = station.plant.GetBodyByName("gripper_body", station.arms[arm].gripper)
        names = {inspector.GetName(g) for g in station.plant.GetCollisionGeometriesForBody(body)}
        assert {n.split("::")[-1] for n in names} == {"body_collision", "cup_a_collision", "cup_b_collision"}
    assert station.suction.params.max_force == 44.0 and len(station.suction.params.cups) == 2
    # Both grippers put the TCP at the cup faces 12 cm from the flange: the learned paths hold for either.
    double = ArmKinematics(scenario.models, "left").tcp_pose(REST["left"])
    single = ArmKinematics(load_scenario().models, "left").tcp_pose(REST["left"])
    assert double.IsExactlyEqualTo(single)


@pytest.mark.slow
def test_the_double_cup_plans_verifies_and_executes_the_changed_scene(nine_demos, tmp_path, capsys):
    """``lfd run --yes`` with both arms carrying the double cup: every part placed and
    fastened, nothing touched that should not be; then the plan is refused for
    execution once the scenario's arms carry the round cup again."""
    db = tmp_path / "robot.db"
    shutil.copy(nine_demos, db)
    scenario = tmp_path / "double_cup.yaml"
    shutil.copy(DOUBLE_CUP_SCENARIO, scenario)
    status, out, err = run_lfd(["run", "--yes", "--db", db, "--out", tmp_path / "out", "--scenario", scenario], capsys)
    assert status == 0, out[-3000:] + err[-3000:]
    summary = json.loads((tmp_path / "out" / "run.json").read_text())
    placement = summary["execution"]["placement"]
    assert set(placement) == set(load_assembly(DEFAULT_ASSEMBLY).parts) - {"base_part"}
    for part, p in placement.items():
        assert p["demonstrated_mm"] < 3.0 and p["demonstrated_deg"] < 2.0 and p["fastened"], (part, p)
    assert summary["execution"]["collisions"] == [] and summary["execution"]["disturbed"] == []
    verification = json.loads((tmp_path / "out" / "plan" / "verification.json").read_text())
    assert verification["gripper"] == "double_cup"
    # The cell's gripper changed back after planning: the stored plan is not executed.
    scenario.write_text(scenario.read_text().replace("  gripper: double_cup\n", "  gripper: suction_cup\n"))
    status, out, err = run_lfd(["execute", "--out", tmp_path / "out" / "plan"], capsys)
    assert status == 2, out + err
    assert "its arms carry the suction_cup gripper, but the plan" in err + out
    assert "was verified for the double_cup gripper: plan again with this scenario" in err + out
    assert "Traceback" not in err


def test_a_grasp_whose_cups_miss_the_face_is_a_violation_named_for_the_gripper():
    spec = load_assembly(DEFAULT_ASSEMBLY).parts["left_side_part"]

    def grasp(x, above=0.0):  # the part in the TCP frame, the cup down on (above) its top face
        return RigidTransform(CUP_DOWN, [x, 0.0, SIDE_PART[2] / 2 + above]).inverse()

    for gripper in (SUCTION_CUP, DOUBLE_CUP):
        assert seal_at_grasp(grasp(0.0), spec, SIDE_PART, gripper, time_s=1.0, part="left_side_part") is None
        above = seal_at_grasp(grasp(0.0, above=0.005), spec, SIDE_PART, gripper, time_s=1.0, part="left_side_part")
        assert above is not None and above.kind == "no seal"  # 5 mm above the face
    assert seal_at_grasp(grasp(0.015), spec, SIDE_PART, SUCTION_CUP, time_s=1.0, part="left_side_part") is None
    off = seal_at_grasp(grasp(0.015), spec, SIDE_PART, DOUBLE_CUP, time_s=1.0, part="left_side_part")
    assert off.describe() == ("no seal at 1.00 s: the double_cup gripper's cups would not seal on left_side_part at "
                              "the grasp (each cup over its face, within 3 mm and 15 deg of it)")


@pytest.mark.slow
def test_verification_refuses_a_plan_whose_double_cup_would_miss_the_part(default_scenario, default_station,
                                                                          learned_model):
    """The same trajectories verified against a belief of the part 15 mm along its length
    from where they grasp it: the round cup still seals there, one of the double cup's
    two cups is past the face's end."""
    originals = scene_objects(default_station, default_station.create_context())
    kinds = {}
    for gripper in ("suction_cup", "double_cup"):
        scenario = replace(default_scenario, models=replace(default_scenario.models, gripper=gripper))
        phase = OnlinePhase(scenario, originals, model=learned_model, frames=3)
        scene = phase.perceive()
        plan = phase.plan(scene, ["left_2"])
        assert plan.passed, plan.subtasks[0].verdict.violations
        part = scene.parts["left_side_part"]
        along = np.array([math.cos(part.yaw), math.sin(part.yaw), 0.0])  # its length: the canonical yaw's axis
        moved = tuple(np.asarray(part.position) + 0.015 * along)
        believed = dict(scene.parts, left_side_part=replace(part, position=moved))
        trajectories = {s.key: s.trajectory for s in plan.subtasks}
        again = verify_scene(scenario, plan.scene.motions, trajectories, parts=believed,
                             obstacles=plan.scene.obstacles, kinematics=plan.scene.kinematics)
        kinds[gripper] = {v.kind for v in again.subtasks[0].verdict.violations}
    assert "no seal" not in kinds["suction_cup"] and "no seal" in kinds["double_cup"], kinds


@pytest.mark.parametrize("gripper", sorted(GRIPPERS))
def test_the_envelope_adaptation_keeps_clear_holds_every_collision_shape_of_the_gripper(gripper):
    """Adaptation keeps the gripper's envelope (a box above the TCP) clear of the tools;
    verification checks its collision shapes. A shape outside the box is one adaptation
    would steer into a tool and verification refuse."""
    from pydrake.geometry import Box, Cylinder
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    from models import resolve

    spec = GRIPPERS[gripper]
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
    Parser(plant).AddModels(str(resolve(spec.model)))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName("gripper_body")
    X_BT = plant.GetFrameByName("tcp").GetFixedPoseInBodyFrame()
    length, width, height = spec.envelope
    shapes = plant.GetCollisionGeometriesForBody(body)
    assert shapes
    for geometry in shapes:
        shape, X_BG = inspector.GetShape(geometry), inspector.GetPoseInFrame(geometry)
        if isinstance(shape, Cylinder):
            r, h = shape.radius(), shape.length()
            corners = [np.array([x * r, y * r, z * h / 2]) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        else:
            assert isinstance(shape, Box), shape
            corners = [np.array([x, y, z]) * shape.size() / 2 for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
        for corner in corners:
            p_T = X_BT.inverse() @ X_BG @ corner  # in the TCP frame: z out of the cups, the envelope above (z < 0)
            assert abs(p_T[0]) <= length / 2 + 1e-9 and abs(p_T[1]) <= width / 2 + 1e-9, (inspector.GetName(geometry), p_T)
            assert -height - 1e-9 <= p_T[2] <= 1e-9, (inspector.GetName(geometry), p_T)
            if spec.round_body:  # inside the upright cylinder adaptation keeps clear
                centre = X_BT.inverse() @ X_BG.translation()
                reach = math.hypot(*centre[:2]) + (r if isinstance(shape, Cylinder) else math.hypot(*p_T[:2] - centre[:2]))
                assert reach <= length / 2 + 1e-9, (inspector.GetName(geometry), reach)
