"""Perception of parts of known outline: a cylinder and an L-bracket among boxes, rendered
by the station (Drake's VTK renderer), found, identified by name and measured."""

import math
from dataclasses import replace

import numpy as np
import pytest
import shapely

from lfd.identification import identify
from workcell import build_station, load_scenario
from workcell.camera import capture
from workcell.objects import SceneObject, scene_objects, symmetric_yaw_difference
from workcell.perception import known_outlines, perceive_frame
from workcell.perception.outline import convex_pieces, signed_distance
from workcell.scenario import ObjectPose
from workcell.scenes import SHAPES_SCENARIO, random_scene, shape_scene

POSITION_TOLERANCE = 0.003  # m, identified parts
YAW_TOLERANCE = 1.5  # deg, modulo the part's symmetry
# What the colour fit gives (bench/bench_shapes.py, seeds 0-49: within 0.2 mm and 0.2
# degrees): far inside the bounds above.
COLOUR_POSITION_TOLERANCE = 0.001
COLOUR_YAW_TOLERANCE = 0.5
SHAPED = ("cylinder", "bracket")


@pytest.fixture(scope="module")
def shapes_scenario():
    return load_scenario(SHAPES_SCENARIO)


@pytest.fixture(scope="module")
def shapes_station(shapes_scenario):
    return build_station(shapes_scenario)


@pytest.fixture(scope="module")
def originals(shapes_station):
    """The demonstration scene's objects, as the demos record them."""
    return scene_objects(shapes_station, shapes_station.create_context())


@pytest.fixture(scope="module")
def known(shapes_scenario):
    return known_outlines(shapes_scenario.assembly.parts)


def camera_xyz(station):
    return station.plant.GetFrameByName("camera_optical").CalcPoseInWorld(
        station.plant.CreateDefaultContext()).translation()


def look(scenario, known, frames=5):
    station = build_station(scenario)
    context = station.create_context()
    frame = capture(station, context, frames=frames)
    return frame, perceive_frame(frame, known=known), {o.name: o for o in scene_objects(station, context)}


def errors(detected, truth):
    position = np.linalg.norm(np.asarray(detected.position) - truth.position)
    yaw = abs(math.degrees(symmetric_yaw_difference(detected.yaw, truth.yaw, truth.size, truth.yaw_symmetry)))
    return position, yaw


@pytest.mark.parametrize("seed", range(3))
def test_the_cylinder_and_the_bracket_are_found_and_identified(seed, shapes_scenario, shapes_station, originals,
                                                                known):
    """Parts moved up to 12 cm and turned any amount, one or two obstacles, noise on."""
    scenario = shape_scene(seed, camera_xyz=camera_xyz(shapes_station), scenario=shapes_scenario)
    frame, result, truth = look(scenario, known)
    recognised = {o.part: o for o in result.objects if o.part is not None}
    assert set(recognised) == set(SHAPED)
    found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
    assert set(found.parts) == set(scenario.parts) and not found.missing
    for name in SHAPED:
        detected = found.parts[name]
        assert detected.yaw_symmetry == shapes_scenario.assembly.parts[name].yaw_symmetry
        assert np.allclose(detected.size, shapes_scenario.assembly.parts[name].size)
        position, yaw = errors(detected, truth[name])
        assert position < POSITION_TOLERANCE and yaw < YAW_TOLERANCE, (name, position, yaw)
        assert detected.measured_in_colour, name
        assert position < COLOUR_POSITION_TOLERANCE and yaw < COLOUR_YAW_TOLERANCE, (name, position, yaw)
    assert found.parts["cylinder"].yaw == 0.0  # a round part's yaw says nothing: reported 0
    # The box in the same scene keeps its accuracy, and the obstacles are obstacles.
    position, yaw = errors(found.parts["base_part"], truth["base_part"])
    assert position < COLOUR_POSITION_TOLERANCE and yaw < COLOUR_YAW_TOLERANCE, (position, yaw)
    assert found.parts["base_part"].part is None and found.parts["base_part"].yaw_symmetry is None
    assert len(found.obstacles) == len(scenario.obstacles)
    for obstacle in scenario.obstacles:
        detected = min(found.obstacles, key=lambda o: np.linalg.norm(o.position[:2] - obstacle.pose.xy))
        assert detected.part is None and np.linalg.norm(detected.position[:2] - obstacle.pose.xy) < 0.05
        if not detected.uncertain:  # an obstacle may stand half hidden; then it says so
            assert np.linalg.norm(detected.position[:2] - obstacle.pose.xy) < 0.01
            assert np.all(np.abs(detected.size - truth[obstacle.name].size) < 0.01)


def test_an_l_turned_half_round_is_reported_turned_half_round(shapes_scenario, originals, known):
    """The L has no symmetry: turned by 180 degrees it is not the same (a box's yaw would
    fold it back onto the first)."""
    yaws = {}
    for turn in (0.0, 180.0):
        pose = shapes_scenario.parts["bracket"]
        scenario = replace(shapes_scenario, parts={**shapes_scenario.parts,
                                                   "bracket": ObjectPose(xy=pose.xy, yaw_deg=pose.yaw_deg + turn)})
        frame, result, truth = look(scenario, known)
        found = identify(result.objects, originals, frame=frame, table_z=result.table_height)
        position, yaw = errors(found.parts["bracket"], truth["bracket"])
        assert position < COLOUR_POSITION_TOLERANCE and yaw < COLOUR_YAW_TOLERANCE, (turn, position, yaw)
        yaws[turn] = found.parts["bracket"].yaw
    assert abs(math.degrees(math.remainder(yaws[180.0] - yaws[0.0], 2 * math.pi))) == pytest.approx(180.0, abs=0.5)


def test_boxes_alone_are_measured_as_without_known_outlines(default_scenario, default_station, known):
    """A scene of boxes (the gripper's parts and obstacles) perceived with the mesh parts'
    outlines known: nothing is taken for a cylinder or an L, every box is as before."""
    for seed in (3, 7):
        scenario = random_scene(default_scenario, np.random.default_rng(seed), camera_xyz=camera_xyz(default_station),
                                obstacles=(2, 2)).with_seed(seed)
        station = build_station(scenario)
        frame = capture(station, station.create_context(), frames=5)
        plain, with_known = perceive_frame(frame), perceive_frame(frame, known=known)
        assert [o.part for o in with_known.objects] == [None] * len(plain.objects)
        for a, b in zip(plain.objects, with_known.objects):
            assert np.array_equal(a.position, b.position) and a.yaw == b.yaw and np.array_equal(a.size, b.size)


def test_signed_distances_to_a_non_convex_outline_are_exact(known):
    """Against shapely, at points in and around the L and the cylinder's polygon."""
    rng = np.random.default_rng(0)
    for shape in known:
        polygon = shapely.Polygon(shape.outline)
        points = rng.uniform(-0.07, 0.07, (500, 2))
        expected = [polygon.exterior.distance(shapely.Point(p)) * (-1 if polygon.contains(shapely.Point(p)) else 1)
                    for p in points]
        assert np.allclose(signed_distance(points, shape.outline), expected, atol=1e-12)
        # The convex pieces cover the outline exactly.
        pieces = shapely.union_all([shapely.Polygon(shape.outline[p]) for p in convex_pieces(shape.outline)])
        assert pieces.symmetric_difference(polygon).area < 1e-12
        assert all(shapely.Polygon(shape.outline[p]).convex_hull.area == pytest.approx(
            shapely.Polygon(shape.outline[p]).area) for p in shape.pieces)
    bracket = next(shape for shape in known if shape.name == "bracket")
    assert bracket.on_hull.sum() == 4  # the two edges of its inner corner are off the hull


def test_a_mesh_part_record_keeps_its_symmetry_and_a_box_record_its_form():
    bracket = SceneObject("bracket", (0.6, -0.4, 0.815), 2.9, (0.1, 0.08, 0.03), yaw_symmetry=1)
    assert SceneObject.from_dict(bracket.to_dict()) == bracket
    box = SceneObject("base_part", (0.8, 0.0, 0.82), 0.1, (0.2, 0.08, 0.04))
    assert set(box.to_dict()) == {"name", "position", "yaw", "size"}  # stored demos digest as before
    # A part turned by 180 degrees is a different pose for the L, the same for a box.
    assert symmetric_yaw_difference(math.pi, 0.0, bracket.size, 1) == pytest.approx(math.pi)
    assert symmetric_yaw_difference(math.pi, 0.0, box.size) == pytest.approx(0.0)
    assert symmetric_yaw_difference(1.0, 0.0, (0.07, 0.07, 0.05), 0) == 0.0
