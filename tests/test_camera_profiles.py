"""The head camera's profiles (docs/cell.md): the RealSense D435-like one's sizes,
intrinsics and lens, its stereo noise, edges and shadows, a distorted colour image
undistorted from a bag, a CameraInfo's distortion models, perception on it; an unknown
profile refused."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import camera_bags
from camera_bags import SyntheticBag, write_bag
from lfd.bag_camera_poses import pose_in_world, static_poses
from lfd.bag_files import deserialized, open_bag, raw_messages, topic_connections
from lfd.identification import identify
from lfd.rgbd_bags import read_bag_picture
from workcell import load_scenario, parse_scenario
from workcell.camera import CameraModel, camera_models, capture, registered_color
from workcell.camera_profiles import PROFILES, REALSENSE_D435
from workcell.lens import LensDistortion
from workcell.objects import scene_objects, symmetric_yaw_difference
from workcell.perception import perceive_frame
from workcell.rgbd_recording import record_scene_bag
from workcell.ros2_images import (
    CameraFrames,
    CameraTopics,
    ImageMessageError,
    camera_info_message,
    lens_distortion_from_info,
)
from workcell.scenario import DEFAULT_SCENARIO, ScenarioError
from workcell.station import build_station
from workcell.stereo_depth import StereoDepthNoise, add_stereo_depth_noise, stereo_shadow
from workcell.yaml_files import read_yaml

REALSENSE = DEFAULT_SCENARIO.parent / "realsense_d435.yaml"


@pytest.fixture(scope="module")
def realsense():
    """The default scene seen by the RealSense-like camera: (scenario, station, context)."""
    scenario = load_scenario(REALSENSE)
    station = build_station(scenario)
    return scenario, station, station.create_context()


def _fov_deg(pixels: int, focal: float) -> float:
    return math.degrees(2 * math.atan(pixels / 2 / focal))


def test_the_realsense_profile_has_the_d435s_images_and_lens(realsense):
    scenario, station, context = realsense
    camera = scenario.camera
    assert camera.profile is REALSENSE_D435
    assert (camera.width, camera.height) == (848, 480)
    assert _fov_deg(camera.width, camera.focal_px) == pytest.approx(87, abs=1.5)
    assert _fov_deg(camera.height, camera.focal_px) == pytest.approx(58, abs=1.5)
    assert (camera.color_width, camera.color_height) == (1280, 720)
    assert _fov_deg(camera.color_width, camera.color_focal_px) == pytest.approx(69, abs=1.5)
    assert _fov_deg(camera.color_height, camera.color_focal_px) == pytest.approx(42, abs=1.5)
    frame = capture(station, context)
    assert frame.depth.shape == (480, 848) and frame.color.shape == (480, 848, 3)
    assert frame.color_hd.shape == (720, 1280, 3)
    assert (frame.camera.fx, frame.camera.cx, frame.camera.cy) == (440.0, 424.0, 240.0)
    assert (frame.color_camera.fx, frame.color_camera.cx, frame.color_camera.cy) == (920.0, 640.0, 360.0)
    # The Kinect-like profile is the default, and its camera as it was.
    kinect = load_scenario(DEFAULT_SCENARIO).camera
    assert kinect.profile is PROFILES["kinect_v2"] and kinect.profile.color_distortion is None
    assert (kinect.width, kinect.focal_px, kinect.color_width, kinect.color_focal_px) == (512, 365.0, 1920, 1066.0)


def test_record_bag_states_the_colour_lens_and_the_bag_reads_as_the_live_camera(realsense, tmp_path):
    """The colour image is written as its lens bends it, its CameraInfo states the
    distortion; read back and undistorted, the picture is the live camera's bit for bit."""
    scenario, station, context = realsense
    record_scene_bag(station, context, tmp_path / "bag", frames=3, start_ns=camera_bags.EPOCH_NS)
    reader = open_bag(tmp_path / "bag")
    try:
        connections = topic_connections(reader, "/rgb/camera_info", "sensor_msgs/msg/CameraInfo", "bag", "--x")
        _, raw = next(iter(raw_messages(reader, connections, "bag")))
        info = deserialized(raw, "sensor_msgs/msg/CameraInfo", "/rgb/camera_info", "bag")
    finally:
        reader.close()
    assert info.distortion_model == "plumb_bob"
    assert tuple(info.d) == REALSENSE_D435.color_distortion.coefficients
    assert (info.width, info.height, info.k[0], info.k[2]) == (1280, 720, 920.0, 639.5)
    picture = read_bag_picture(tmp_path / "bag", models=scenario.models, frames=3)
    live = capture(station, context, frames=3)
    assert np.array_equal(picture.frame.color_hd, live.color_hd)
    assert np.array_equal(picture.frame.depth, live.depth)
    assert np.array_equal(picture.frame.color, live.color)


def test_stereo_noise_grows_with_the_square_of_the_distance():
    """A flat table seen square-on at 1 m and at 2 m: the depth's spread is
    z**2 * sigma_d / (f * b), four times larger at twice the distance."""
    noise = StereoDepthNoise(focal_px=440.0)
    rng = np.random.default_rng(0)
    spreads = {}
    for z in (1.0, 2.0):
        table = np.full((200, 300), z, dtype=np.float32)
        noisy = add_stereo_depth_noise(table, rng, noise)
        assert np.all(noisy > 0)  # a flat table shadows nothing
        spreads[z] = float(np.std(noisy - table))
        assert spreads[z] == pytest.approx(z**2 * 0.08 / (440.0 * 0.050), rel=0.02)
    assert spreads[2.0] / spreads[1.0] == pytest.approx(4.0, rel=0.03)


def _edges(depth: np.ndarray, jump: float) -> np.ndarray:
    """The pixels whose 4-neighbourhood spans a depth step above ``jump`` (m)."""
    valid = np.isfinite(depth) & (depth > 0)
    padded = np.pad(np.where(valid, depth, np.nan), 1, constant_values=np.nan)
    around = np.stack([padded[1:-1, 1:-1], padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]])
    with np.errstate(invalid="ignore"):
        return valid & (np.fmax.reduce(around) - np.fmin.reduce(around) > jump)


def test_the_simulators_stereo_noise_is_the_model_about_the_exact_depth(realsense):
    _, station, context = realsense
    ideal = np.array(station.diagram.GetOutputPort("depth_image_ideal").Eval(context).data)[:, :, 0]
    noisy = np.array(station.diagram.GetOutputPort("depth_image").Eval(context).data)[:, :, 0]
    noise = REALSENSE_D435.depth_noise(440.0)
    seen = np.isfinite(ideal) & (ideal > 0) & (noisy > 0) & ~_edges(ideal, noise.edge_jump)
    normalised = (noisy[seen] - ideal[seen]) / noise.sigma_at(ideal[seen])
    assert np.std(normalised) == pytest.approx(1.0, rel=0.03) and abs(np.mean(normalised)) < 0.02


def test_the_second_imagers_shadow_is_a_band_left_of_a_box():
    """A box 1 m away before a wall 2 m away: the band of the wall left of the box is
    f * b * (1/1 - 1/2) = 11 px wide; right of it and on the box nothing is lost."""
    depth = np.full((40, 100), 2.0, dtype=np.float32)
    depth[10:30, 50:70] = 1.0
    shadow = stereo_shadow(depth, focal_px=440.0, baseline_m=0.050)
    band = 440.0 * 0.050 * (1 / 1.0 - 1 / 2.0)
    assert not shadow[:10].any() and not shadow[30:].any() and not shadow[:, 50:].any()
    rows = shadow[10:30]
    assert np.all(rows.sum(axis=1) == round(band)) and np.all(rows[:, 50 - round(band):50])


def test_the_simulators_shadows_lie_left_of_the_parts(realsense):
    """The simulated camera loses its shadow's pixels; on the table each has something
    nearer just to its right (a part's left edge), nothing nearer on its left. (Nearer
    than the table, the robot's steep faces turned from the second imager are shadowed
    too.)"""
    _, station, context = realsense
    ideal = np.array(station.diagram.GetOutputPort("depth_image_ideal").Eval(context).data)[:, :, 0]
    noisy = np.array(station.diagram.GetOutputPort("depth_image").Eval(context).data)[:, :, 0]
    shadow = stereo_shadow(ideal, focal_px=440.0, baseline_m=0.050)
    assert np.all(noisy[shadow] == 0)
    lost = shadow & (ideal > 1.0) & ~_edges(ideal, 0.02)
    assert 20 < np.count_nonzero(lost)
    rows, cols = np.nonzero(lost)
    for row, col in zip(rows, cols):
        right = ideal[row, col + 1:col + 40]
        assert np.any(np.isfinite(right) & (right > 0) & (right < ideal[row, col] - 0.01)), (row, col)
        left = ideal[row, max(col - 40, 0):col]
        # Nothing nearer just left of it: the band is the left side's, not the right's.
        assert not np.any(np.isfinite(left[-1:]) & (left[-1:] > 0) & (left[-1:] < ideal[row, col] - 0.05))


def test_a_stereo_edge_reads_the_nearer_depth_or_nothing():
    """Across a depth step the match takes the nearer surface (the foreground fattens)
    or fails (0), about half the time each; off the step the depth is the surface's."""
    depth = np.full((40, 100), 2.0, dtype=np.float32)
    depth[10:30, 50:70] = 1.0
    noise = StereoDepthNoise(focal_px=440.0)
    noisy = add_stereo_depth_noise(depth, np.random.default_rng(3), noise)
    edge = _edges(depth, noise.edge_jump) & ~stereo_shadow(depth, focal_px=440.0, baseline_m=0.050)
    read = noisy[edge]
    assert 0.3 < np.mean(read == 0) < 0.7
    assert np.all(np.abs(read[read > 0] - 1.0) < 5 * noise.sigma_at(1.0))
    off = ~_edges(depth, noise.edge_jump) & (noisy > 0)
    assert np.all(np.abs(noisy[off] - depth[off]) < 5 * noise.sigma_at(depth[off]))


def _brown_conrady(x: np.ndarray, y: np.ndarray, d: tuple) -> tuple:
    """The plumb_bob model written out: where the lens puts the normalised point (x, y)."""
    k1, k2, p1, p2, k3 = d
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2**3
    return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
            y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def test_a_distorted_bag_is_undistorted_to_within_a_pixel(tmp_path, monkeypatch):
    """Bright spots drawn where the lens puts known pinhole points (the plumb_bob model
    written out, not OpenCV's): after the bag reader's undistortion each spot's centre is
    within a pixel of its pinhole point, though the lens moved the outer ones by pixels."""
    spec = SyntheticBag(distortion="plumb_bob", color_shape=(144, 256))
    _, color_camera = camera_bags.cameras(spec)
    d = (0.1, -0.05, 0.0, 0.0, 0.01)  # what camera_bags writes as D
    h, w = spec.color_shape
    grid = np.array([(u, v) for u in np.linspace(20, w - 21, 6) for v in np.linspace(15, h - 16, 4)])
    x = (grid[:, 0] - (color_camera.cx - 0.5)) / color_camera.fx
    y = (grid[:, 1] - (color_camera.cy - 0.5)) / color_camera.fy
    xd, yd = _brown_conrady(x, y, d)
    distorted = np.stack([xd * color_camera.fx + color_camera.cx - 0.5, yd * color_camera.fy + color_camera.cy - 0.5],
                         axis=1)
    assert np.abs(distorted - grid).max() > 3  # the lens moves the outer spots by pixels
    rows, cols = np.mgrid[0:h, 0:w]

    def spots(_spec):
        image = np.zeros((h, w))
        for u, v in distorted:
            image += np.exp(-((cols - u) ** 2 + (rows - v) ** 2) / (2 * 1.5**2))
        grey = np.clip(np.rint(image * 250), 0, 255).astype(np.uint8)
        return np.stack([grey] * 3, axis=-1)

    monkeypatch.setattr(camera_bags, "color_image", spots)
    bag = write_bag(tmp_path / "bag", spec)
    picture = read_bag_picture(bag, models=load_scenario(DEFAULT_SCENARIO).models, frames=3)
    seen = picture.frame.color_hd[:, :, 0].astype(float)
    for u, v in grid:
        near = (np.abs(cols - u) <= 5) & (np.abs(rows - v) <= 5)
        weight = seen * near
        centre = np.array([(weight * cols).sum(), (weight * rows).sum()]) / weight.sum()
        assert np.linalg.norm(centre - (u, v)) < 1.0, (u, v, centre)


def test_an_unknown_profile_is_refused_naming_the_known_ones():
    data = read_yaml(DEFAULT_SCENARIO)
    data["camera"] = {"profile": "zed2"}
    with pytest.raises(ScenarioError) as refused:
        parse_scenario(data, source="scene.yaml")
    message = str(refused.value)
    assert "camera.profile" in message and "'zed2'" in message
    assert "kinect_v2" in message and "realsense_d435" in message
    # A profile's defaults give way to the scenario's own keys.
    data["camera"] = {"profile": "realsense_d435", "width": 640, "height": 360}
    camera = parse_scenario(data, source="scene.yaml").camera
    assert (camera.width, camera.height, camera.focal_px, camera.color_width) == (640, 360, 440.0, 1280)


def test_perception_on_the_realsense_profile_finds_every_part(realsense):
    """The default scene through the D435-like camera: every part identified within 2 mm
    and 1 degree (100 seeded scenes: bench/bench_perception.py --profile realsense_d435)."""
    _, station, context = realsense
    frame = capture(station, context, frames=9)
    truth = {o.name: o for o in scene_objects(station, context)}
    result = perceive_frame(frame)
    found = identify(result.objects, list(truth.values()), frame=frame, table_z=result.table_height)
    assert not found.missing and set(found.parts) == set(station.assembly.parts)
    for name, part in found.parts.items():
        assert np.linalg.norm(part.position - truth[name].position) < 0.002, name
        assert math.degrees(abs(symmetric_yaw_difference(part.yaw, truth[name].yaw, truth[name].size))) < 1.0, name


def test_without_noise_the_realsense_depth_is_exact(realsense):
    scenario, _, _ = realsense
    quiet = build_station(replace(scenario, camera=replace(scenario.camera, noise=False)))
    context = quiet.create_context()
    ideal = np.array(quiet.diagram.GetOutputPort("depth_image_ideal").Eval(context).data)[:, :, 0]
    depth = np.array(quiet.diagram.GetOutputPort("depth_image").Eval(context).data)[:, :, 0]
    np.testing.assert_array_equal(depth, ideal)


def test_a_camera_infos_distortion_is_read_by_model_or_refused_by_name():
    camera = CameraModel(500.0, 500.0, 320.0, 240.0, np.eye(4))
    rational = LensDistortion("rational_polynomial", (0.1, -0.02, 0.001, 0.0, 0.003, 0.05, -0.01, 0.002))
    info = camera_info_message(camera, width=640, height=480, stamp=0, frame_id="rgb", distortion=rational)
    assert lens_distortion_from_info(info) == rational
    assert lens_distortion_from_info(camera_info_message(camera, width=640, height=480, stamp=0,
                                                         frame_id="rgb")) is None  # D zero: a pinhole
    info.distortion_model, info.d = "plumb_bob", np.array([0.1, -0.02, 0.0])
    with pytest.raises(ImageMessageError, match="plumb_bob distortion of 3 coefficients"):
        lens_distortion_from_info(info)
    info.distortion_model, info.d = "equidistant", np.array([0.1, -0.02, 0.01, 0.0])
    with pytest.raises(ImageMessageError,
                       match="'equidistant' lens distortion model.*plumb_bob and rational_polynomial"):
        lens_distortion_from_info(info)


def _interior(mask: np.ndarray, pixels: int) -> np.ndarray:
    """``mask`` (h, w) of bool eroded by ``pixels``: away from its edges."""
    inner = mask.copy()
    for _ in range(pixels):
        inner[1:-1, 1:-1] &= inner[:-2, 1:-1] & inner[2:, 1:-1] & inner[1:-1, :-2] & inner[1:-1, 2:]
        inner[[0, -1], :] = inner[:, [0, -1]] = False
    return inner


def test_registration_through_the_lens_puts_each_parts_colour_on_its_depth_pixels(realsense):
    """The colour registered to the stereo depth (OpenCV's projectPoints through the colour
    lens, remap) is, on every part's depth pixels, the colour the depth camera's own place
    renders there (the truth), to within the colour noise; the same raw image taken for a
    pinhole's puts the parts' edges off. The colour camera is where the profile says."""
    scenario, station, context = realsense
    frame = capture(station, context)
    depth_camera, color_camera = camera_models(station, context)
    offset = np.linalg.inv(depth_camera.X_WC) @ color_camera.X_WC
    assert np.allclose(offset[:3, 3], REALSENSE_D435.color_offset_m, atol=1e-12)
    assert np.allclose(offset[:3, :3], np.eye(3), atol=1e-12)
    assert np.array_equal(frame.color_camera.X_WC, color_camera.X_WC)

    def port(name):
        return np.array(station.diagram.GetOutputPort(name).Eval(context).data)

    truth = port("color_image_ideal")[:, :, :3].astype(float)
    labels = port("label_image")[:, :, 0]
    raw = port("color_image_hd")[:, :, :3].copy()
    for name, body in station.part_bodies.items():
        inner = _interior(labels == int(body.index()), 2) & (frame.depth > 0)
        assert np.count_nonzero(inner) > 200, name
        error = np.abs(frame.color[inner].astype(float) - truth[inner]).mean()
        assert error < 2.5, (name, error)  # the colour noise: 3 levels a channel, about 2.4 on average
    # Off the image's centre the lens moves the parts' edges by pixels.
    parts = np.isin(labels, [int(body.index()) for body in station.part_bodies.values()]) & (frame.depth > 0)
    as_pinhole = registered_color(frame.depth, frame.camera, raw, color_camera)
    through_lens = np.abs(frame.color[parts].astype(float) - truth[parts]).mean()
    assert through_lens < 0.6 * np.abs(as_pinhole[parts].astype(float) - truth[parts]).mean()


def test_the_recorded_bags_tf_static_carries_the_profiles_colour_offset(realsense, tmp_path):
    """/tf_static places the colour optical frame at the profile's offset from the depth
    optical frame (15 mm to its left), not the directives' 52 mm; the Kinect-like camera's
    stays the directives'."""
    for scenario_file, offset in ((REALSENSE, REALSENSE_D435.color_offset_m), (DEFAULT_SCENARIO, (0.052, 0.0, 0.0))):
        if scenario_file == REALSENSE:
            _, station, context = realsense
        else:
            station = build_station(load_scenario(scenario_file))
            context = station.create_context()
        bag = tmp_path / scenario_file.stem
        record_scene_bag(station, context, bag, frames=1, start_ns=camera_bags.EPOCH_NS)
        reader = open_bag(bag)
        try:
            poses = static_poses(reader, CameraTopics(), "bag")
        finally:
            reader.close()
        frames = CameraFrames()
        X_WD = pose_in_world(poses, frames.depth, world=frames.world, image_topic="depth", where="bag")
        X_WC = pose_in_world(poses, frames.color, world=frames.world, image_topic="colour", where="bag")
        assert np.allclose((np.linalg.inv(X_WD) @ X_WC)[:3, 3], offset, atol=1e-9), scenario_file.stem


def test_a_scenario_key_gives_another_colour_offset_or_the_directives():
    """camera.color_offset_m: the profile's by default; the directives' color_optical with
    ``directives``; a measured offset as given; a word or a metre-scale offset refused."""
    data = read_yaml(REALSENSE)
    assert parse_scenario(data, source="rs.yaml").camera.color_offset_m == (-0.015, 0.0, 0.0)
    assert load_scenario(DEFAULT_SCENARIO).camera.color_offset_m is None
    for given, expected in (("directives", (0.052, 0.0, 0.0)), ([-0.0147, 0.0001, 0.0], (-0.0147, 0.0001, 0.0))):
        data["camera"] = {"profile": "realsense_d435", "color_offset_m": given}
        scenario = parse_scenario(data, source="rs.yaml")
        station = build_station(scenario, cameras=False)
        plant = station.plant
        context = plant.CreateDefaultContext()
        X_DC = plant.GetFrameByName("color_optical").CalcPose(context, plant.GetFrameByName("camera_optical"))
        assert np.allclose(X_DC.translation(), expected, atol=1e-12) and np.allclose(X_DC.rotation().matrix(), np.eye(3))
    for bad, words in (("beside", "expected \\[x, y, z\\] in metres"), ([0.0, 0.0], "expected a list of 3 numbers"),
                       ([0.6, 0.0, 0.0], "more than 0.5 m from the depth camera")):
        data["camera"] = {"profile": "realsense_d435", "color_offset_m": bad}
        with pytest.raises(ScenarioError, match=words):
            parse_scenario(data, source="rs.yaml")
