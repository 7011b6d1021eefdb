"""The scene as a rosbag2 of RGB-D frames: ``lfd scene record-bag`` writes it, ``lfd
perceive --bag`` reads it and finds what the live camera finds; bad bags are refused
with the fix (docs/real_camera.md)."""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil

import numpy as np
import pytest

from camera_bags import SyntheticBag, cameras, color_image, depth_images, write_bag
from bad_inputs import assert_clean_refusal, run_lfd, source_database
from lfd.cli import main
from lfd.rgbd_bags import read_bag_picture
from workcell import load_scenario
from workcell.camera import capture, median_depth
from workcell.rgbd_recording import record_scene_bag
from workcell.scenario import DEFAULT_SCENARIO
from workcell.station import build_station

CHANGED = DEFAULT_SCENARIO.parent / "changed.yaml"
MODELS = load_scenario(CHANGED).models


@pytest.fixture(scope="module")
def demos(request, tmp_path_factory):
    """A copy of the nine demos: the originals to identify against."""
    path = tmp_path_factory.mktemp("camera_bags") / "lfd.db"
    shutil.copy(source_database(request), path)
    return path


def _perceived(argv: list, capsys) -> dict:
    status, out, err = run_lfd(["perceive", "--scenario", CHANGED, "--json", *argv], capsys)
    assert status == 0, err[-3000:]
    return json.loads(out)


@pytest.fixture(scope="module")
def live(demos, tmp_path_factory):
    """What ``lfd perceive`` finds with the simulator's camera in the changed scene."""
    folder = tmp_path_factory.mktemp("live")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["perceive", "--scenario", str(CHANGED), "--db", str(demos), "--json",
                     "--png", str(folder / "live.png")]) == 0
    return json.loads(out.getvalue())


def _worst(live: dict, other: dict) -> tuple:
    """(mm, degrees): the largest difference of a part's or an obstacle's position and yaw."""
    a, b = live["identification"], other["identification"]
    assert set(a["parts"]) == set(b["parts"]) and len(a["obstacles"]) == len(b["obstacles"])
    assert a["missing"] == b["missing"] == []
    pairs = [(a["parts"][n], b["parts"][n]) for n in a["parts"]] + list(zip(a["obstacles"], b["obstacles"]))
    mm = max(1000 * math.dist(p["position"], q["position"]) for p, q in pairs)
    deg = max(abs((math.degrees(p["yaw"] - q["yaw"]) + 180) % 360 - 180) for p, q in pairs)
    return mm, deg


# 32FC1 with raw (or PNG) colour is the simulated picture bit for bit: the detections agree
# to 1e-12 mm (the camera's pose goes through a quaternion). 16UC1 rounds depth to 1 mm:
# measured 0.086 mm and 0.027 degrees at most in this scene; JPEG (quality 95) moves the
# colour edges: 0.105 mm and 0.060 degrees.
@pytest.mark.slow
@pytest.mark.parametrize("depth, color, storage, mm, deg", [("32FC1", "raw", "sqlite3", 1e-6, 1e-6),
                                                            ("16UC1", "raw", "mcap", 0.1, 0.05),
                                                            ("32FC1", "jpeg", "mcap", 0.15, 0.1)])
def test_a_recorded_scene_is_perceived_as_the_live_camera_does(depth, color, storage, mm, deg, live, demos,
                                                               tmp_path, capsys):
    bag = tmp_path / "scene"
    status, out, err = run_lfd(["scene", "record-bag", "--scenario", CHANGED, "--out", bag, "--depth", depth,
                                "--color", color, "--storage", storage], capsys)
    assert status == 0, err[-3000:]
    assert "9 frames" in out
    found = _perceived(["--db", demos, "--png", tmp_path / "bag.png", "--bag", bag], capsys)
    assert len(found["identification"]["parts"]) == 5 and len(found["identification"]["obstacles"]) == 1
    worst = _worst(live, found)
    assert worst[0] <= mm and worst[1] <= deg, worst
    assert found["warnings"] == live["warnings"]
    assert (tmp_path / "bag.png").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["changed.yaml", "double_cup.yaml"])
def test_the_bag_replays_the_live_cameras_frame(scenario, tmp_path):
    """32FC1 depth and raw colour: the frame perception takes is the live one (the camera
    poses to 1e-15 through their quaternions), the robot's pixels the same (with either
    gripper)."""
    loaded = load_scenario(DEFAULT_SCENARIO.parent / scenario)
    station = build_station(loaded)
    context = station.create_context()
    frame = capture(station, context, frames=9)
    record_scene_bag(station, context, tmp_path / "scene", frames=9, storage="mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scene"]
    assert sorted(p.name for p in (tmp_path / "scene").iterdir()) == ["metadata.yaml", "scene.mcap"]
    picture = read_bag_picture(tmp_path / "scene", models=loaded.models, frames=9)
    assert picture.frames == 9 and picture.notes == []
    assert np.array_equal(picture.frame.depth, frame.depth)
    assert np.array_equal(picture.frame.color_hd, frame.color_hd)
    assert np.array_equal(picture.frame.robot_mask, frame.robot_mask)
    for ours, theirs in ((picture.frame.camera, frame.camera), (picture.frame.color_camera, frame.color_camera)):
        assert (ours.fx, ours.fy, ours.cx, ours.cy) == (theirs.fx, theirs.fy, theirs.cx, theirs.cy)
        assert np.allclose(ours.X_WC, theirs.X_WC, rtol=0, atol=1e-15)


def test_fewer_frames_than_asked_are_said(demos, tmp_path, capsys):
    bag = tmp_path / "scene"
    status, _, err = run_lfd(["scene", "record-bag", "--scenario", CHANGED, "--out", bag, "--frames", 3], capsys)
    assert status == 0, err[-3000:]
    status, out, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", demos, "--png", tmp_path / "p.png",
                                "--bag", bag], capsys)
    assert status == 0, err[-3000:]
    assert "the bag holds 3 depth frames on /depth/image_raw, fewer than the 9 asked: the depth is the median of 3" \
        in out


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
@pytest.mark.parametrize("depth, color", [("32FC1", "raw"), ("16UC1", "jpeg"), ("32FC1", "png"), ("16UC1", "raw")])
def test_every_encoding_and_storage_reads_back(storage, depth, color, tmp_path):
    spec = SyntheticBag(storage=storage, depth_encoding=depth, color_format=color)
    picture = read_bag_picture(write_bag(tmp_path / "bag", spec), models=MODELS, frames=9)
    images = depth_images(spec)
    if depth == "16UC1":  # 0 for no return and for too far
        images = [np.where(np.isinf(d), np.float32(0), d) for d in images]
    written = median_depth(images)
    assert picture.frames == 3 and "fewer than the 9 asked" in picture.notes[0]
    read = picture.frame.depth
    assert np.array_equal(read == 0, written == 0)
    if depth == "32FC1":  # metres, NaN for no return, +inf too far: exactly
        assert np.array_equal(read, written)
    else:  # millimetres, rounded
        seen = written > 0
        assert np.all(np.abs(read[seen] - written[seen]) <= 0.0005 + 1e-6)
    colour = picture.frame.color_hd.astype(int) - color_image(spec)
    assert np.abs(colour).max() <= (0 if color != "jpeg" else 12)
    depth_camera, color_camera = cameras(spec)
    assert (picture.frame.camera.fx, picture.frame.camera.cx) == (depth_camera.fx, depth_camera.cx)
    assert np.allclose(picture.frame.color_camera.X_WC, color_camera.X_WC, atol=1e-12)
    assert picture.frame.color.shape == (*spec.depth_shape, 3)


@pytest.mark.parametrize("spec, words", [
    (SyntheticBag(without=("/depth/image_raw",)), ["no topic /depth/image_raw in the bag",
                                                   "/rgb/image_raw (sensor_msgs/msg/Image)", "--depth-topic"]),
    (SyntheticBag(encoding="16SC1"), ["a depth image in 16SC1, which lfd does not read", "16UC1", "32FC1"]),
    (SyntheticBag(without=("/depth/camera_info",)), ["no topic /depth/camera_info", "--depth-info-topic"]),
    (SyntheticBag(without=("/rgb/image_raw",)), ["no topic /rgb/image_raw", "--color-topic"]),
    (SyntheticBag(depth_info_shape=(50, 60)), ["is 64 x 48 pixels, its CameraInfo on /depth/camera_info says 60 x 50",
                                               "--depth-info-topic"]),
    (SyntheticBag(zero_depth=True), ["no return in any pixel", "emitter"]),
    (SyntheticBag(color_offset_ns=400_000_000), ["stamped +400.0 ms from it", "synchronised"]),
    (SyntheticBag(tf_frames=("rgb_camera_link",)), ["/tf_static does not place depth_camera_link",
                                                    "/depth/image_raw", "in world", "rgb_camera_link"]),
    (SyntheticBag(without=("/joint_states",)), ["no topic /joint_states", "--joint-topic"]),
    (SyntheticBag(distortion="equidistant"), ["the CameraInfo on /rgb/camera_info", "'equidistant' lens distortion",
                                              "plumb_bob and rational_polynomial", "rectified"]),
    (SyntheticBag(cut_depth=True), ["message 0 on /depth/image_raw", "does not hold its pixels", "damaged"]),
], ids=["missing topic", "encoding", "no camera info", "no colour", "sizes", "all zero", "stamps apart", "no tf",
        "no joints", "distortion", "cut image"])
def test_a_bad_bag_is_refused_with_the_fix_and_nothing_written(spec, words, tmp_path, capsys):
    bag = write_bag(tmp_path / "bag", spec)
    png = tmp_path / "perception.png"
    status, out, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--png", png,
                                "--bag", bag], capsys)
    assert_clean_refusal(status, err, str(bag), *words)
    assert len(err.strip().splitlines()) == 1 and out == ""
    assert not png.exists() and not (tmp_path / "none.db").exists()


def test_no_bag_and_an_existing_out_are_refused(tmp_path, capsys):
    status, _, err = run_lfd(["perceive", "--scenario", CHANGED, "--db", tmp_path / "none.db", "--png",
                              tmp_path / "p.png", "--bag", tmp_path / "missing"], capsys)
    assert_clean_refusal(status, err, "no such file or folder")
    (tmp_path / "taken").mkdir()
    status, _, err = run_lfd(["scene", "record-bag", "--scenario", CHANGED, "--out", tmp_path / "taken"], capsys)
    assert_clean_refusal(status, err, "exists", "give another name")
    assert list((tmp_path / "taken").iterdir()) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["taken"]
