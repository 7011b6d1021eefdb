"""A scene bag's camera placed by a calibration file, a camera driver's topic names
(--driver), a CameraInfo's binning and region of interest, and what is refused: a
calibration malformed, naming a frame the cell lacks, with a quaternion not of unit
length or NaN, a pose that does not see the table, depth frames out of order
(docs/real_camera.md)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
from dataclasses import replace

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, Writer

from bad_inputs import assert_clean_refusal, run_lfd, source_database
from camera_bags import SyntheticBag, write_bag
from lfd.cli import main
from lfd.rgbd_bags import read_bag_picture
from workcell import load_scenario
from workcell.camera_calibration import cell_frames
from workcell.camera_info_binning import published_info
from workcell.rgbd_recording import STORAGES
from workcell.ros2_images import CAMERA_INFO, camera_info_message, camera_model_from_info
from workcell.ros2_types import typestore
from workcell.scenario import DEFAULT_SCENARIO

CHANGED = DEFAULT_SCENARIO.parent / "changed.yaml"
MODELS = load_scenario(CHANGED).models


@pytest.fixture(scope="module")
def demos(request, tmp_path_factory):
    """A copy of the nine demos: the originals to identify against."""
    path = tmp_path_factory.mktemp("calibration") / "lfd.db"
    shutil.copy(source_database(request), path)
    return path


@pytest.fixture(scope="module")
def scene_bag(tmp_path_factory):
    """The changed scene recorded: three frames, the Azure Kinect's names."""
    bag = tmp_path_factory.mktemp("scene") / "scene"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["scene", "record-bag", "--scenario", str(CHANGED), "--out", str(bag), "--frames", "3"]) == 0
    return bag


def _perceived(argv: list, capsys) -> dict:
    status, out, err = run_lfd(["perceive", "--scenario", CHANGED, "--json", *argv], capsys)
    assert status == 0, err[-3000:]
    return json.loads(out)


def _worst(a: dict, b: dict) -> float:
    """mm: the largest difference of a part's position."""
    a, b = a["identification"]["parts"], b["identification"]["parts"]
    assert set(a) == set(b) and len(a) == 5
    return max(1000 * math.dist(a[n]["position"], b[n]["position"]) for n in a)


def _transform(parent: str, child: str, X: np.ndarray) -> dict:
    from pydrake.math import RotationMatrix

    q = RotationMatrix(X[:3, :3]).ToQuaternion()
    return {"parent": parent, "child": child, "translation": dict(zip("xyz", map(float, X[:3, 3]))),
            "rotation": {"x": q.x(), "y": q.y(), "z": q.z(), "w": q.w()}}


def _write_yaml(path, data) -> str:
    import yaml

    path.write_text(yaml.safe_dump(data))
    return str(path)


def _cameras_in(frame: str) -> tuple:
    """(X_FD, X_FC): the simulated depth and colour cameras in the cell's ``frame``."""
    cell = cell_frames(MODELS)
    inverse = np.linalg.inv(cell[frame])
    return inverse @ cell["torso::camera_optical"], inverse @ cell["torso::color_optical"]


@pytest.mark.parametrize("form", ["plain colour, depth by tf", "easy_handeye2 depth, colour by tf", "both"])
def test_a_calibration_places_the_camera_as_tf_static_does(form, scene_bag, demos, tmp_path, capsys):
    X_TD, X_TC = _cameras_in("torso::torso")
    if form.startswith("plain"):
        data = _transform("torso::torso", "rgb_camera_link", X_TC)
    elif form.startswith("easy"):
        plain = _transform("torso::torso", "depth_camera_link", X_TD)
        data = {"parameters": {"name": "head", "calibration_type": "eye_on_base",
                               "robot_base_frame": "torso::torso", "robot_effector_frame": "left_arm::tool0",
                               "tracking_base_frame": "depth_camera_link", "tracking_marker_frame": "marker"},
                "transform": {"translation": plain["translation"], "rotation": plain["rotation"]}}
    else:
        data = {"transforms": [_transform("torso::torso", "rgb_camera_link", X_TC),
                               _transform("rgb_camera_link", "depth_camera_link", np.linalg.inv(X_TC) @ X_TD)]}
    calibration = _write_yaml(tmp_path / "head.calib", data)
    common = ["--db", demos, "--png", tmp_path / "p.png", "--bag", scene_bag]
    calibrated = _perceived([*common, "--calibration", calibration], capsys)
    assert _worst(_perceived(common, capsys), calibrated) < 1e-6
    assert calibrated["calibration"] == calibration


def test_the_file_wins_over_tf_static(scene_bag, demos, tmp_path, capsys):
    """A bag whose /tf_static puts the camera 5 cm off, with a file that places it right:
    the picture is the right one."""
    X_WD, X_WC = _cameras_in("world")
    wrong = tmp_path / "wrong_tf"

    def shifted(topic, message):
        for transform in message.transforms:
            transform.transform.translation.x += 0.05
        return message

    _rewritten(scene_bag, wrong, shifted, topics=("/tf_static",))
    calibration = _write_yaml(tmp_path / "c.yaml", {"transforms": [
        _transform("world", "depth_camera_link", X_WD), _transform("world", "rgb_camera_link", X_WC)]})
    common = ["--db", demos, "--png", tmp_path / "p.png"]
    assert _worst(_perceived([*common, "--bag", scene_bag], capsys),
                  _perceived([*common, "--bag", wrong, "--calibration", calibration], capsys)) < 1e-6
    assert not np.allclose(read_bag_picture(wrong, models=MODELS, frames=1).frame.camera.X_WC, X_WD)


def _bad_calibration(tmp_path, text: str):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


GOOD = """parent: world
child: depth_camera_link
translation: {x: 0.45, y: 0.0, z: 1.8}
rotation: {x: %s, y: %s, z: %s, w: %s}
"""
DOWN = (-0.6630, 0.6630, -0.2457, 0.2457)  # looking down at the table from the head, about


@pytest.mark.parametrize("text, words", [
    ("parent: world\nchild: [", ["not valid YAML"]),
    ("parent: world\nchild: depth_camera_link\ntranslation: {x: 0, y: 0}\nrotation: {x: 0, y: 0, z: 0, w: 1}\n",
     ["translation", "missing key 'z'"]),
    (GOOD.replace("parent: world", "parent: camera_mount") % DOWN,
     ["frame camera_mount", "not a frame of the cell", "world, torso::torso, table::table"]),
    (GOOD % (0.5, 0.5, 0.5, 0.9), ["has length 1.249", "not 1", "unit quaternion"]),
    (GOOD % (".nan", 0, 0, 1), ["rotation.x", "finite number"]),
    (GOOD.replace("z: 1.8", "z: 0.5") % DOWN, ["does not see the table", "below the table top"]),
    (GOOD % (0, 0, 0, 1), ["does not see the table", "away from the table"]),
    ("parameters: {calibration_type: eye_in_hand, robot_base_frame: world, tracking_base_frame: d}\n"
     "transform: {translation: {x: 0, y: 0, z: 0}, rotation: {x: 0, y: 0, z: 0, w: 1}}\n",
     ["eye_in_hand", "eye_on_base"]),
], ids=["malformed", "missing", "unknown frame", "not unit", "nan", "below the table", "looking away", "eye in hand"])
def test_a_bad_calibration_is_refused_with_the_fix_and_nothing_written(text, words, tmp_path, capsys):
    bag = write_bag(tmp_path / "bag", SyntheticBag())
    png = tmp_path / "perception.png"
    calibration = _bad_calibration(tmp_path, text)
    status, out, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--png", png,
                                "--bag", bag, "--calibration", calibration], capsys)
    assert_clean_refusal(status, err, *words)
    assert len(err.strip().splitlines()) == 1 and out == ""
    assert not png.exists() and not (tmp_path / "none.db").exists()


def test_a_calibration_without_a_bag_and_depth_out_of_order_are_refused(tmp_path, capsys):
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--calibration",
                              tmp_path / "c.yaml"], capsys)
    assert_clean_refusal(status, err, "--calibration", "give the bag with --bag")
    bag = write_bag(tmp_path / "bag", SyntheticBag(reversed_stamps=True))
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--png",
                              tmp_path / "p.png", "--bag", bag], capsys)
    assert_clean_refusal(status, err, "depth image 1 on /depth/image_raw", "-33.3 ms", "out of order")
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("driver", ["realsense2_camera", "orbbec"])
def test_a_drivers_names_go_round_the_loop(driver, scene_bag, demos, tmp_path, capsys):
    bag = tmp_path / "driver_bag"
    status, out, err = run_lfd(["scene", "record-bag", "--scenario", CHANGED, "--out", bag, "--frames", 3,
                                "--driver", driver], capsys)
    assert status == 0, err[-3000:]
    from workcell.camera_drivers import DRIVERS

    assert DRIVERS[driver].topics.depth in out and "/depth/image_raw " not in out.replace("/camera/depth", "")
    common = ["--db", demos, "--png", tmp_path / "p.png"]
    assert _worst(_perceived([*common, "--bag", scene_bag], capsys),
                  _perceived([*common, "--bag", bag, "--driver", driver], capsys)) < 1e-6
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, *common, "--bag", bag], capsys)
    assert_clean_refusal(status, err, "no topic /depth/image_raw", DRIVERS[driver].topics.depth)
    # a topic option over the preset
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, *common, "--bag", bag, "--driver", driver,
                              "--depth-topic", "/elsewhere"], capsys)
    assert_clean_refusal(status, err, "no topic /elsewhere")


def test_a_driver_of_registered_depth_is_not_recorded_from_the_simulator(tmp_path, capsys):
    status, _, err = run_lfd(["scene", "record-bag", "--scenario", CHANGED, "--out", tmp_path / "b", "--driver",
                              "iai_kinect2"], capsys)
    assert_clean_refusal(status, err, "/kinect2/qhd/camera_info", "registered", "two cameras")
    assert not (tmp_path / "b").exists()


def test_binning_and_roi_are_folded_into_the_intrinsics():
    from workcell.camera import CameraModel, project

    full = CameraModel(600.0, 610.0, 320.0, 240.0, np.eye(4))
    info = camera_info_message(full, width=640, height=480, stamp=0, frame_id="d")
    points = np.array([[0.1, -0.05, 1.0], [-0.2, 0.1, 1.5]])
    uv = project(full, points)
    for bx, by, roi in ((2, 2, None), (1, 1, (40, 20, 400, 300)), (2, 4, (40, 20, 400, 300))):
        binned = replace(info, binning_x=bx, binning_y=by)
        x0, y0 = 0, 0
        if roi is not None:
            x0, y0, w, h = roi
            binned = replace(binned, roi=replace(info.roi, x_offset=x0, y_offset=y0, width=w, height=h))
        published = published_info(binned)
        model = camera_model_from_info(published, np.eye(4))
        expected = np.stack([(uv[:, 0] - x0) / bx, (uv[:, 1] - y0) / by], axis=1)  # pixel-edge coordinates
        assert np.allclose(project(model, points), expected, rtol=0, atol=1e-9)
        w, h = (640, 480) if roi is None else roi[2:]
        assert (published.width, published.height) == (w // bx, h // by)


def _rewritten(source, target, change, topics=("/depth/image_raw", "/depth/camera_info")) -> None:
    """The bag ``source`` written again at ``target``, each message on ``topics`` passed
    through ``change(topic, message)``."""
    store = typestore()
    with Reader(source) as reader, Writer(target, version=8, storage_plugin=STORAGES["sqlite3"]) as writer:
        out = {c.id: writer.add_connection(c.topic, c.msgtype, typestore=store) for c in reader.connections}
        for connection, time, raw in reader.messages():
            if connection.topic in topics:
                message = change(connection.topic, store.deserialize_cdr(raw, connection.msgtype))
                raw = store.serialize_cdr(message, connection.msgtype)
            writer.write(out[connection.id], time, raw)


def _cropped(x0: int, y0: int, w: int, h: int, bin_: int):
    def change(topic, message):
        if message.__msgtype__ == CAMERA_INFO:
            return replace(message, binning_x=bin_, binning_y=bin_,
                           roi=replace(message.roi, x_offset=x0, y_offset=y0, width=w, height=h))
        pixels = np.frombuffer(bytes(message.data), dtype="<f4").reshape(message.height, message.width)
        cut = pixels[y0:y0 + h, x0:x0 + w]
        if bin_ > 1:  # the block's mean, as a sensor bins
            cut = cut.reshape(h // bin_, bin_, w // bin_, bin_).mean(axis=(1, 3)).astype("<f4")
        cut = np.ascontiguousarray(cut)
        return replace(message, height=cut.shape[0], width=cut.shape[1], step=cut.strides[0],
                       data=np.frombuffer(cut.tobytes(), dtype=np.uint8))
    return change


def test_a_cropped_and_a_binned_bag_are_read_with_their_intrinsics(scene_bag, demos, tmp_path, capsys):
    full = read_bag_picture(scene_bag, models=MODELS, frames=3)
    cropped, binned = tmp_path / "cropped", tmp_path / "binned"
    h, w = full.frame.depth.shape
    _rewritten(scene_bag, cropped, _cropped(8, 6, w - 16, h - 12, 1))
    _rewritten(scene_bag, binned, _cropped(0, 0, w, h, 2))
    picture = read_bag_picture(cropped, models=MODELS, frames=3)
    assert np.array_equal(picture.frame.depth, full.frame.depth[6:h - 6, 8:w - 8])
    camera, whole = picture.frame.camera, full.frame.camera
    assert (camera.fx, camera.fy, camera.cx, camera.cy) == (whole.fx, whole.fy, whole.cx - 8, whole.cy - 6)
    picture = read_bag_picture(binned, models=MODELS, frames=3)
    assert picture.frame.depth.shape == (h // 2, w // 2)
    assert (picture.frame.camera.fx, picture.frame.camera.cx) == (whole.fx / 2, whole.cx / 2)
    common = ["--db", demos, "--png", tmp_path / "p.png"]
    live = _perceived([*common, "--bag", scene_bag], capsys)
    assert _worst(live, _perceived([*common, "--bag", cropped], capsys)) < 0.5
    # Half the resolution is too coarse for every part (4 of the 6 objects are found),
    # but the table is where the full picture has it.
    assert abs(_perceived([*common, "--bag", binned], capsys)["table_height_m"] - live["table_height_m"]) < 1e-3


def test_a_region_outside_the_sensor_is_refused(scene_bag, tmp_path, capsys):
    bad = tmp_path / "bad"
    _rewritten(scene_bag, bad, lambda topic, m: replace(m, roi=replace(m.roi, x_offset=100, width=m.width))
               if m.__msgtype__ == CAMERA_INFO else m)
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--png",
                              tmp_path / "p.png", "--bag", bad], capsys)
    assert_clean_refusal(status, err, "the CameraInfo on /depth/camera_info", "region of interest", "outside")


def test_a_driver_of_registered_depth_is_read(tmp_path, capsys):
    """kinect2_bridge's quarter HD: one CameraInfo and one optical frame for the depth
    and the colour registered to it."""
    from workcell.camera_drivers import DRIVERS

    driver = DRIVERS["iai_kinect2"]
    spec = SyntheticBag(registered=True, color_shape=SyntheticBag().depth_shape)
    bag = write_bag(tmp_path / "bag", spec, topics=driver.topics, frames=driver.frames)
    picture = read_bag_picture(bag, models=MODELS, frames=3, topics=driver.topics)
    depth_camera, color_camera = picture.frame.camera, picture.frame.color_camera
    assert np.array_equal(depth_camera.X_WC, color_camera.X_WC) and depth_camera.fx == color_camera.fx
    assert picture.frame.color.shape == picture.frame.color_hd.shape
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--png",
                              tmp_path / "p.png", "--bag", bag], capsys)
    assert_clean_refusal(status, err, "no topic /depth/image_raw", "/kinect2/qhd/image_depth_rect")


def test_a_calibration_a_few_millimetres_off_moves_the_parts_by_as_much(scene_bag, demos, tmp_path, capsys):
    """The camera placed 3 mm further along the world's x than it is: every part is
    found 3 mm further too (the robot's edges the mask then misses are no objects)."""
    X_WD, X_WC = _cameras_in("world")
    shift = np.eye(4)
    shift[:3, 3] = [0.003, 0.0, 0.0]
    calibration = _write_yaml(tmp_path / "c.yaml", {"transforms": [
        _transform("world", "depth_camera_link", shift @ X_WD), _transform("world", "rgb_camera_link", shift @ X_WC)]})
    common = ["--db", demos, "--png", tmp_path / "p.png", "--bag", scene_bag]
    by_tf, by_file = _perceived(common, capsys), _perceived([*common, "--calibration", calibration], capsys)
    for name, part in by_tf["identification"]["parts"].items():
        moved = np.subtract(by_file["identification"]["parts"][name]["position"], part["position"])
        assert np.allclose(moved[:2], [0.003, 0.0], atol=3e-4), (name, moved)


def test_run_and_station_refuse_a_bad_bag_or_calibration_before_any_work(tmp_path, capsys):
    bag = write_bag(tmp_path / "bag", SyntheticBag())
    bad = _bad_calibration(tmp_path, GOOD.replace("parent: world", "parent: camera_mount") % DOWN)
    status, _, err = run_lfd(["run", "--yes", "--db", tmp_path / "lfd.db", "--out", tmp_path / "out", "--bag", bag,
                              "--calibration", bad], capsys)
    assert_clean_refusal(status, err, "frame camera_mount", "not a frame of the cell")
    status, _, err = run_lfd(["station", "--db", tmp_path / "lfd.db", "--out", tmp_path / "out", "--bag",
                              tmp_path / "missing"], capsys)
    assert_clean_refusal(status, err, "no such file or folder")
    status, _, err = run_lfd(["execute", "--out", tmp_path / "none", "--calibration", bad], capsys)
    assert status == 2 and "Traceback" not in err
    assert not (tmp_path / "lfd.db").exists() and not (tmp_path / "out").exists()


MOVEIT_LAUNCH = '''""" Static transform publisher acquired via MoveIt 2 hand-eye calibration """
""" EYE-TO-HAND: world -> depth_camera_link """
from launch import LaunchDescription
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    nodes = [
        Node(
            package="tf2_ros",
            executable="static_transform_publisher",
            output="log",
            arguments=[
                "--frame-id",
                "world",
                "--child-frame-id",
                "depth_camera_link",
%s
            ],
        ),
    ]
    return LaunchDescription(nodes)
'''


@pytest.mark.parametrize("rotation", ["quaternion", "roll pitch yaw"])
def test_moveits_launch_file_places_the_camera(rotation, scene_bag, demos, tmp_path, capsys):
    from pydrake.math import RollPitchYaw, RotationMatrix

    X_WD, _ = _cameras_in("world")
    values = dict(zip(("--x", "--y", "--z"), X_WD[:3, 3]))
    if rotation == "quaternion":
        q = RotationMatrix(X_WD[:3, :3]).ToQuaternion()
        values.update({"--qx": q.x(), "--qy": q.y(), "--qz": q.z(), "--qw": q.w()})
    else:
        rpy = RollPitchYaw(RotationMatrix(X_WD[:3, :3]))
        values.update({"--roll": rpy.roll_angle(), "--pitch": rpy.pitch_angle(), "--yaw": rpy.yaw_angle()})
    lines = "\n".join(f'                "{flag}",\n                "{float(value)!r}",' for flag, value in values.items())
    lines += '\n                # "--roll",\n                # "0.3",'  # MoveIt leaves the other form commented out
    launch = tmp_path / "camera_calib_pose.launch.py"
    launch.write_text(MOVEIT_LAUNCH % lines)
    common = ["--db", demos, "--png", tmp_path / "p.png", "--bag", scene_bag]
    assert _worst(_perceived(common, capsys), _perceived([*common, "--calibration", launch], capsys)) < 1e-6
    launch.write_text(MOVEIT_LAUNCH % '                "--x",\n                "north",')
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, *common, "--calibration", launch], capsys)
    assert_clean_refusal(status, err, "--x north is not a number")
