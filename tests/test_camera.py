"""The head camera's depth image against the geometry the plant says is there."""

from dataclasses import replace

import numpy as np
import pytest

from workcell import build_station
from workcell.camera import DepthNoiseParams, capture, project


def camera_rays(station, context):
    """Camera position and, per pixel, the ray (world, shape (h, w, 3)) with unit depth."""
    camera = station.scenario.camera
    plant = station.plant
    X_WC = plant.GetFrameByName("camera_optical").CalcPoseInWorld(plant.GetMyContextFromRoot(context))
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    cx, cy = camera.width / 2, camera.height / 2  # pixel (u, v) is centred at (u+.5, v+.5)
    d_C = np.stack([(u + 0.5 - cx) / camera.focal_px, (v + 0.5 - cy) / camera.focal_px, np.ones_like(u, float)], -1)
    return X_WC.translation(), d_C @ X_WC.rotation().matrix().T


def depth_of_plane(origin, rays, z):
    """Depth at which each pixel's ray meets the horizontal plane at height z."""
    return (z - origin[2]) / rays[..., 2]


def images(station, context):
    ideal = np.array(station.diagram.GetOutputPort("depth_image_ideal").Eval(context).data)[:, :, 0]
    noisy = np.array(station.diagram.GetOutputPort("depth_image").Eval(context).data)[:, :, 0]
    return ideal.copy(), noisy.copy()


def table_pixels(station, context, origin, rays, margin=0.08):
    """Pixels whose ray meets the table top away from its edges and from every part."""
    depth = depth_of_plane(origin, rays, station.table_top_z)
    hit = origin + depth[..., None] * rays
    table_center, half = np.array([0.8, 0.0]), np.array([0.4, 0.7]) - 0.02
    mask = np.all(np.abs(hit[..., :2] - table_center) < half, axis=-1)
    for name in station.part_bodies:
        xy = station.part_pose(context, name).translation()[:2]
        mask &= np.linalg.norm(hit[..., :2] - xy, axis=-1) > 0.12 + margin
    return mask, depth


def depth_edges(ideal):
    """Pixels whose 4-neighbourhood spans a depth step, in the noise-free image."""
    finite = np.where(np.isfinite(ideal), ideal, 10.0)
    padded = np.pad(finite, 1, mode="edge")
    neighbourhood = np.stack([padded[1:-1, 1:-1], padded[:-2, 1:-1], padded[2:, 1:-1],
                              padded[1:-1, :-2], padded[1:-1, 2:]])
    return neighbourhood.max(0) - neighbourhood.min(0) > DepthNoiseParams().edge_jump


@pytest.fixture(scope="module")
def scene(default_station):
    context = default_station.create_context()
    origin, rays = camera_rays(default_station, context)
    ideal, noisy = images(default_station, context)
    return default_station, context, origin, rays, ideal, noisy


def test_ideal_depth_shows_the_table_plane(scene):
    station, context, origin, rays, ideal, _ = scene
    mask, expected = table_pixels(station, context, origin, rays)
    assert mask.sum() > 20_000  # the table away from the parts: a third of its pixels
    error = np.abs(ideal[mask] - expected[mask])
    # The resting arms hide a corner of the table; the rest is the plane to 1 mm.
    assert np.mean(error < 0.001) > 0.9


def top_face_pixel(station, context, name, origin, rays):
    """The pixel nearest the ray through the centre of a part's top face."""
    X_WP = station.part_pose(context, name)
    top = X_WP.translation() + [0, 0, station.assembly.parts[name].height / 2]
    directions = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    offset = top - origin
    miss = np.linalg.norm(np.cross(directions, offset), axis=-1)
    v, u = np.unravel_index(np.argmin(miss), miss.shape)
    return v, u, top[2]


def test_every_part_is_at_the_depth_the_plant_says(scene):
    station, context, origin, rays, ideal, noisy = scene
    for name in station.part_bodies:
        v, u, top_z = top_face_pixel(station, context, name, origin, rays)
        expected = depth_of_plane(origin, rays[v, u], top_z)
        assert abs(ideal[v, u] - expected) < 0.001, name
        patch = noisy[v - 1: v + 2, u - 1: u + 2]
        patch = patch[patch > 0]
        sigma = DepthNoiseParams().noise_at_1m * expected**2
        assert abs(np.median(patch) - expected) < 4 * sigma, name


def test_noise_follows_the_model(scene):
    station, context, origin, rays, ideal, noisy = scene
    mask, expected = table_pixels(station, context, origin, rays)
    mask &= (np.abs(ideal - expected) < 0.001) & ~depth_edges(ideal)  # not hidden by an arm
    sigma = DepthNoiseParams().noise_at_1m * expected[mask] ** 2
    normalised = (noisy[mask] - expected[mask]) / sigma
    assert abs(normalised.mean()) < 0.05
    assert 0.9 < normalised.std() < 1.1
    # Farther is noisier: sigma grows with depth squared.
    near = expected[mask] < np.percentile(expected[mask], 20)
    far = expected[mask] > np.percentile(expected[mask], 80)
    residual = noisy[mask] - expected[mask]
    assert residual[far].std() > 1.3 * residual[near].std()


def test_unreliable_pixels_lie_on_depth_edges(scene):
    _, _, _, _, ideal, noisy = scene
    dropped = (noisy == 0) & (ideal > 0) & np.isfinite(ideal)
    assert dropped.sum() > 50  # the parts' outlines
    assert np.all(depth_edges(ideal)[dropped])


def test_noise_is_seeded_and_can_be_turned_off(default_scenario):
    def noisy_image(scenario):
        station = build_station(scenario)
        return images(station, station.create_context())

    ideal, a = noisy_image(default_scenario)
    _, b = noisy_image(default_scenario)
    _, c = noisy_image(default_scenario.with_seed(1))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    quiet = replace(default_scenario, camera=replace(default_scenario.camera, noise=False))
    _, clean = noisy_image(quiet)
    np.testing.assert_array_equal(clean, ideal)


def test_camera_matches_the_kinect(default_scenario):
    camera = default_scenario.camera
    assert (camera.width, camera.height) == (512, 424)
    fov_x = np.degrees(2 * np.arctan(camera.width / 2 / camera.focal_px))
    assert fov_x == pytest.approx(70, abs=1.0)
    assert np.degrees(camera.fov_y_rad) == pytest.approx(60, abs=1.0)


def test_the_colour_camera_matches_the_kinect_and_sees_the_parts_where_they_are(default_scenario, default_station):
    """The Kinect v2's colour camera: 1920 x 1080, 84 x 54 degrees, 5.2 cm beside the depth
    camera; a part's centre projects onto the part's colour."""
    camera = default_scenario.camera
    assert (camera.color_width, camera.color_height) == (1920, 1080)
    assert np.degrees(2 * np.arctan(camera.color_width / 2 / camera.color_focal_px)) == pytest.approx(84, abs=1)
    assert np.degrees(2 * np.arctan(camera.color_height / 2 / camera.color_focal_px)) == pytest.approx(54, abs=1)
    context = default_station.create_context()
    frame = capture(default_station, context)
    assert frame.color_hd.shape == (1080, 1920, 3)
    assert np.linalg.norm(frame.color_camera.X_WC[:3, 3] - frame.camera.X_WC[:3, 3]) == pytest.approx(0.052)
    for name, spec in default_station.assembly.parts.items():
        top = default_station.part_pose(context, name).translation() + [0, 0, spec.size[2] / 2]
        u, v = project(frame.color_camera, top[None])[0]
        seen = frame.color_hd[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3].reshape(-1, 3).astype(float)
        table = np.array([0.78, 0.72, 0.6]) * 255
        # Lit faces are shaded, so compare the hue: nearer the part's paint than the table's.
        paint = np.array(spec.color[:3]) * 255
        hue = seen.mean(axis=0) / max(seen.mean(), 1.0)
        assert np.linalg.norm(hue - paint / max(paint.mean(), 1.0)) < np.linalg.norm(hue - table / table.mean()), name


def test_colour_noise_is_seeded_and_can_be_turned_off(default_scenario):
    def colour(scenario):
        station = build_station(scenario)
        context = station.create_context()
        noisy = np.array(station.diagram.GetOutputPort("color_image_hd").Eval(context).data)[:, :, :3]
        return noisy.astype(float), station

    a, station = colour(default_scenario)
    b, _ = colour(default_scenario)
    c, _ = colour(default_scenario.with_seed(1))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # The noise is what the model says, about the noise-free rendering.
    context = station.create_context()
    ideal = capture_ideal_hd(station, context)
    assert np.std(a - ideal) == pytest.approx(DepthNoiseParams().color_noise, rel=0.1)
    quiet = replace(default_scenario, camera=replace(default_scenario.camera, noise=False))
    clean, _ = colour(quiet)
    np.testing.assert_array_equal(clean, ideal)


def capture_ideal_hd(station, context):
    """The colour camera's image without noise, rendered by its sensor directly."""
    sensor = station.diagram.GetSubsystemByName("color_camera")
    image = sensor.color_image_output_port().Eval(sensor.GetMyContextFromRoot(context))
    return np.array(image.data)[:, :, :3].astype(float)
