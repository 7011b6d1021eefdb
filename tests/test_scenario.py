"""Scenario files: the default scene, and one refused file per kind of error."""

import numpy as np
import pytest
import yaml

from workcell import DEFAULT_SCENARIO, ScenarioError, load_scenario, parse_scenario


@pytest.fixture
def default_data():
    return yaml.safe_load(DEFAULT_SCENARIO.read_text())


def refused(data, *fragments):
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, source="scene.yaml")
    message = str(err.value)
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_default_scenario_is_the_demonstration_scene(default_scenario):
    assert set(default_scenario.parts) == {
        "base_part", "top_part", "black_part", "left_side_part", "right_side_part"}
    assert default_scenario.obstacles == ()
    assembly = default_scenario.assembly
    assert [(s.part, s.arm) for s in assembly.demonstrated_sequence] == [
        ("top_part", "left"), ("black_part", "right"),
        ("left_side_part", "left"), ("right_side_part", "right")]
    left, right = assembly.parts["left_side_part"], assembly.parts["right_side_part"]
    assert (left.size == right.size).all() and left.mass == right.mass
    assert assembly.parts["black_part"].mass == 1.0


def test_an_obstacle_is_accepted(default_data):
    default_data["obstacles"] = [{"name": "toolbox", "xy": [0.8, 0.25], "yaw_deg": 10,
                                  "size": [0.25, 0.1, 0.12]}]
    scenario = parse_scenario(default_data)
    assert scenario.obstacles[0].size == (0.25, 0.1, 0.12)


def test_unknown_top_level_key(default_data):
    default_data["partz"] = {}
    refused(default_data, "scene.yaml", "unknown key 'partz'", "known keys")


def test_unknown_nested_key(default_data):
    default_data["parts"]["top_part"]["yaw"] = 10
    refused(default_data, "parts.top_part", "unknown key 'yaw'", "yaw_deg")


def test_unknown_part(default_data):
    default_data["parts"]["screw"] = {"xy": [0.7, 0.0]}
    refused(default_data, "parts.screw", "unknown part", "black_part")


def test_negative_size(default_data):
    default_data["obstacles"] = [{"name": "box", "xy": [0.8, 0.3], "size": [0.1, -0.05, 0.1]}]
    refused(default_data, "obstacles[0].size", "positive")


def test_part_intersecting_the_table(default_data):
    default_data["parts"]["black_part"]["z"] = 0.81
    refused(default_data, "parts.black_part.z", "intersects the table", "mm below")


def test_part_intersecting_another_part(default_data):
    default_data["parts"]["black_part"]["xy"] = [0.83, 0.02]
    refused(default_data, "parts.black_part", "intersects parts.base_part")


def test_obstacle_on_a_part(default_data):
    default_data["obstacles"] = [{"name": "wrench", "xy": [0.62, 0.40], "size": [0.2, 0.03, 0.02]}]
    refused(default_data, "obstacles[0] (wrench)", "intersects parts.top_part")


def test_pose_outside_the_table(default_data):
    default_data["parts"]["top_part"]["xy"] = [0.62, 0.69]
    refused(default_data, "parts.top_part", "outside the table", "y in [-0.70, 0.70]")


def test_millimetres_instead_of_metres(default_data):
    default_data["parts"]["top_part"]["xy"] = [620, 380]
    refused(default_data, "parts.top_part", "outside the table", "positions are in metres")


def test_yaw_in_radians_range_is_fine_but_huge_yaw_is_refused(default_data):
    default_data["parts"]["top_part"]["yaw_deg"] = 720
    refused(default_data, "parts.top_part.yaw_deg", "degrees")


def test_not_a_number(default_data):
    default_data["parts"]["top_part"]["xy"] = [float("nan"), 0.3]
    refused(default_data, "parts.top_part.xy[0]", "finite")


def test_camera_range(default_data):
    default_data["camera"]["near_m"] = 5.0
    refused(default_data, "camera", "near_m", "far_m")


def test_missing_model_file(default_data):
    default_data["models"]["directives"] = "package://lfd_models/cell/ur5_cell.dmd.yaml"
    refused(default_data, "models.directives", "no such file")


def test_the_former_model_keys_point_to_the_directives(default_data):
    default_data["models"] = {"arm": "package://lfd_models/ur10/ur10.urdf"}
    refused(default_data, "models.arm", "models.directives")


def test_directives_without_an_arm_are_refused(default_data, tmp_path):
    from models import resolve
    from workcell.cell import DEFAULT_DIRECTIVES

    text = resolve(DEFAULT_DIRECTIVES).read_text()
    cut = tmp_path / "one_arm.dmd.yaml"
    cut.write_text(text.replace("name: right_gripper", "name: spare_gripper"))
    default_data["models"]["directives"] = str(cut)
    refused(default_data, "one_arm.dmd.yaml", "right_gripper")


def test_a_cell_with_other_mounts_is_a_file(default_data, tmp_path):
    """Moving the arms 5 cm apart is one edit of the directives: every plant follows."""
    from models import resolve
    from verify.collision import CellChecker
    from workcell import arm_kinematics
    from workcell.cell import DEFAULT_DIRECTIVES
    from workcell.station import build_station

    wide = tmp_path / "wide.dmd.yaml"
    wide.write_text(resolve(DEFAULT_DIRECTIVES).read_text().replace("[0.10, 0.30, 1.00]", "[0.10, 0.35, 1.00]"))
    default_data["models"]["directives"] = str(wide)
    scenario = parse_scenario(default_data, source="wide.yaml")
    default = parse_scenario(yaml.safe_load(DEFAULT_SCENARIO.read_text()), source="default.yaml")
    moved = arm_kinematics(scenario.models)["left"].shoulder_position() - \
        arm_kinematics(default.models)["left"].shoulder_position()
    assert np.allclose(moved, [0.0, 0.05, 0.0])
    station = build_station(scenario)
    X = station.plant.EvalBodyPoseInWorld(station.plant.CreateDefaultContext(),
                                          station.plant.GetBodyByName("base_link", station.arms["left"].arm))
    assert np.allclose(X.translation(), [0.10, 0.35, 1.00])
    checker = CellChecker.build(scenario, {}, [])
    base = checker.plant.GetBodyByName("base_link", checker.arm_instances["left"][0])
    assert np.allclose(checker.plant.EvalBodyPoseInWorld(checker.context, base).translation(), [0.10, 0.35, 1.00])


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("parts: {top_part: {xy: [0.6, 0.3]\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(ScenarioError, match="expected a mapping"):
        load_scenario(bad)
